!! sph2d_layout: the columns of the packed arrays the step takes (as Clawpack packs q and aux),
!! defined once here; Python reads them through the api's core_layout (pysph2d.core Q, AUX,
!! PAR, DEM_FIELD, DEM_HEAD) and never repeats a number.
!!
!!   q(n, nq)           what a step advances (intent inout): position, velocity, kernel radius R
!!   aux(n, naux)       per-particle inputs the step reads and never writes: volume, initial R,
!!                      the composed rheology and the extra plan accelerations of the effects
!!   par(npar)          the step's real numerics
!!   dem(nx*ny, ndem)   the DEM's nodal fields, node i + (j-1) nx (Fortran dem(nx, ny, ndem))
!!   dem_head(nhead)    the DEM's origin and node spacing
!!
!! Layout (n, ncol), column-major: every column is one quantity of all particles, contiguous, so
!! q(:, iq_x) is the x(n) the modules' per-particle sweeps take, passed without a copy, and a
!! NumPy (n, ncol) array in Fortran order has contiguous column views (sim.x = q[:, Q.x]).
!! Names: each column's name is given at its index (layout_names), so a name cannot drift from
!! its index; Python builds its view from the names.
module sph2d_layout
  use sph2d_kinds, only: ip
  implicit none
  private
  public :: nq, iq_x, iq_y, iq_u, iq_v, iq_radius
  public :: naux, ia_volume, ia_radius0, ia_tau_y, ia_consistency, ia_hb_n, ia_tan_phi, ia_xi_inv, &
            ia_ax_extra, ia_ay_extra
  public :: npar, ipar_gravity, ipar_density, ipar_dt, ipar_av_alpha, ipar_av_beta, ipar_smoothing_k, &
            ipar_rad_lo, ipar_rad_hi, ipar_per_x0, ipar_per_lx, ipar_per_y0, ipar_per_ly, ipar_bend
  public :: ndem, idem_z, idem_zx, idem_zy, idem_zxx, idem_zxy, idem_zyy
  public :: nhead, ihead_x0, ihead_y0, ihead_dx, ihead_dy
  public :: name_len, line_len, q_names, aux_names, par_names, dem_names, head_names, joined

  !! q: the state a step advances
  integer(ip), parameter :: iq_x = 1, iq_y = 2          !! plan position, m
  integer(ip), parameter :: iq_u = 3, iq_v = 4          !! plan velocity, m/s
  integer(ip), parameter :: iq_radius = 5               !! kernel support radius R, m
  integer(ip), parameter :: nq = 5

  !! aux: per-particle inputs
  integer(ip), parameter :: ia_volume = 1               !! volume V, m3
  integer(ip), parameter :: ia_radius0 = 2              !! initial radius R0 (bounds of a variable R), m
  integer(ip), parameter :: ia_tau_y = 3                !! yield stress, Pa
  integer(ip), parameter :: ia_consistency = 4          !! Herschel-Bulkley consistency K, Pa s^n (Bingham: mu)
  integer(ip), parameter :: ia_hb_n = 5                 !! flow index n (1: Bingham)
  integer(ip), parameter :: ia_tan_phi = 6              !! Coulomb friction tan(phi)
  integer(ip), parameter :: ia_xi_inv = 7               !! Voellmy 1/xi, s2/m
  integer(ip), parameter :: ia_ax_extra = 8, ia_ay_extra = 9   !! extra plan accelerations, m/s2
  integer(ip), parameter :: naux = 9

  !! par: the step's real numerics
  integer(ip), parameter :: ipar_gravity = 1            !! g, m/s2
  integer(ip), parameter :: ipar_density = 2            !! rho, kg/m3
  integer(ip), parameter :: ipar_dt = 3                 !! time step, s
  integer(ip), parameter :: ipar_av_alpha = 4, ipar_av_beta = 5   !! artificial viscosity
  integer(ip), parameter :: ipar_smoothing_k = 6        !! R = smoothing_k sqrt(V/H); 0: fixed R
  integer(ip), parameter :: ipar_rad_lo = 7, ipar_rad_hi = 8      !! a variable R stays in [lo, hi] R0
  integer(ip), parameter :: ipar_per_x0 = 9, ipar_per_lx = 10     !! periodic x in [x0, x0 + lx) (lx 0: open)
  integer(ip), parameter :: ipar_per_y0 = 11, ipar_per_ly = 12    !! periodic y in [y0, y0 + ly) (ly 0: open)
  integer(ip), parameter :: ipar_bend = 13             !! 1: the bed's bends turn the velocity at the drift
                                                        !! (speed kept); 0: an explicit curvature force
  integer(ip), parameter :: npar = 13

  !! dem: nodal fields (sph2d_terrain)
  integer(ip), parameter :: idem_z = 1, idem_zx = 2, idem_zy = 3, idem_zxx = 4, idem_zxy = 5, idem_zyy = 6
  integer(ip), parameter :: ndem = 6

  !! dem_head: node (i, j) at (x0 + (i-1) dx, y0 + (j-1) dy)
  integer(ip), parameter :: ihead_x0 = 1, ihead_y0 = 2, ihead_dx = 3, ihead_dy = 4
  integer(ip), parameter :: nhead = 4

  integer, parameter :: name_len = 16     !! longest column name
  integer, parameter :: line_len = 320    !! a group's names joined (at most 20 columns)

contains

  !> The names of a group in index order, separated by single spaces (what Python reads).
  pure function joined(s) result(line)
    character(len=name_len), intent(in) :: s(:)
    character(len=line_len) :: line
    integer :: c
    line = ''
    do c = 1, size(s)
      line = trim(line) // ' ' // trim(s(c))
    end do
    line = adjustl(line)
  end function joined

  pure function q_names() result(s)
    character(len=name_len) :: s(nq)
    s(iq_x) = 'x'
    s(iq_y) = 'y'
    s(iq_u) = 'u'
    s(iq_v) = 'v'
    s(iq_radius) = 'radius'
  end function q_names

  pure function aux_names() result(s)
    character(len=name_len) :: s(naux)
    s(ia_volume) = 'volume'
    s(ia_radius0) = 'radius0'
    s(ia_tau_y) = 'tau_y'
    s(ia_consistency) = 'consistency'
    s(ia_hb_n) = 'hb_n'
    s(ia_tan_phi) = 'tan_phi'
    s(ia_xi_inv) = 'xi_inv'
    s(ia_ax_extra) = 'ax_extra'
    s(ia_ay_extra) = 'ay_extra'
  end function aux_names

  pure function par_names() result(s)
    character(len=name_len) :: s(npar)
    s(ipar_gravity) = 'gravity'
    s(ipar_density) = 'density'
    s(ipar_dt) = 'dt'
    s(ipar_av_alpha) = 'av_alpha'
    s(ipar_av_beta) = 'av_beta'
    s(ipar_smoothing_k) = 'smoothing_k'
    s(ipar_rad_lo) = 'rad_lo'
    s(ipar_rad_hi) = 'rad_hi'
    s(ipar_per_x0) = 'per_x0'
    s(ipar_per_lx) = 'per_lx'
    s(ipar_per_y0) = 'per_y0'
    s(ipar_per_ly) = 'per_ly'
    s(ipar_bend) = 'bend'
  end function par_names

  pure function dem_names() result(s)
    character(len=name_len) :: s(ndem)
    s(idem_z) = 'z'
    s(idem_zx) = 'zx'
    s(idem_zy) = 'zy'
    s(idem_zxx) = 'zxx'
    s(idem_zxy) = 'zxy'
    s(idem_zyy) = 'zyy'
  end function dem_names

  pure function head_names() result(s)
    character(len=name_len) :: s(nhead)
    s(ihead_x0) = 'x0'
    s(ihead_y0) = 'y0'
    s(ihead_dx) = 'dx'
    s(ihead_dy) = 'dy'
  end function head_names

end module sph2d_layout
