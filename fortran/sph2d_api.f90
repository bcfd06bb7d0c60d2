!! sph2d_api: the only file f2py reads. Top-level routines with explicit-shape
!! float64/int arrays and kinds written out as c_double/c_int; each forwards
!! to one core module. No module state anywhere, so every routine is threadsafe.

!> Kernel value and radial derivative at m distances (kernel_id 1 cubic, 2 Wendland C2).
subroutine kernel_values(kernel_id, m, r, radius, w, dwdr)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_kernels, only: kernel_w, kernel_dwdr
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: kernel_id, m
  real(c_double), intent(in) :: r(m), radius
  real(c_double), intent(out) :: w(m), dwdr(m)
  w = kernel_w(kernel_id, r, radius)
  dwdr = kernel_dwdr(kernel_id, r, radius)
end subroutine kernel_values

!> Number of neighbours (self included) within radius, by the cell-linked list (sph2d_neighbours).
subroutine neighbour_counts(n, x, y, radius, per_x0, per_lx, per_y0, per_ly, counts, ierr)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_neighbours, only: neighbour_count
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n
  real(c_double), intent(in) :: x(n), y(n), radius, per_x0, per_lx, per_y0, per_ly
  integer(c_int), intent(out) :: counts(n), ierr
  call neighbour_count(n, x, y, radius, per_x0, per_lx, per_y0, per_ly, counts, ierr)
end subroutine neighbour_counts

!> Vertical depth H_i = sum_j V_j W(r_ij, R_i) at the particles (m).
subroutine depth_sum(n, x, y, vol, rad, kernel_id, per_x0, per_lx, per_y0, per_ly, depth, ierr)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_neighbours, only: cell_grid, grid_build
  use sph2d_depth, only: depth_omega_sorted
  use sph2d_kinds, only: omega_min
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, kernel_id
  real(c_double), intent(in) :: x(n), y(n), vol(n), rad(n), per_x0, per_lx, per_y0, per_ly
  real(c_double), intent(out) :: depth(n)
  integer(c_int), intent(out) :: ierr
  type(cell_grid) :: grid
  real(c_double), allocatable :: hv(:), omega(:), sx(:), sy(:), sc(:)
  logical, allocatable :: clipped(:)
  depth = 0.0_c_double
  if (n == 0) then
    ierr = 0
    return
  end if
  call grid_build(n, x, y, maxval(rad), per_x0, per_lx, per_y0, per_ly, grid, ierr, rad)
  if (ierr /= 0) return
  allocate(hv(n), omega(n), clipped(n), sx(n), sy(n), sc(n))
  clipped = .false.
  sx = 0.0_c_double
  sy = 0.0_c_double
  sc = -1.0_c_double
  ! the step's depth sum (with a fixed radius: no Omega, no walls), the same pairs in the same order
  call depth_omega_sorted(n, x(grid%order), y(grid%order), vol(grid%order), rad(grid%order), clipped, .false., &
                          kernel_id, grid, omega_min, n, sx, sy, sc, hv, omega)
  depth(grid%order) = hv
end subroutine depth_sum

!> Vertical depth on a regular grid of gnx*gny points (flattened a + (c-1)*gnx), m.
subroutine depth_on_grid(n, x, y, vol, rad, kernel_id, gx0, gy0, gdx, gdy, gnx, gny, hgrid)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_depth, only: depth_grid
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, kernel_id, gnx, gny
  real(c_double), intent(in) :: x(n), y(n), vol(n), rad(n), gx0, gy0, gdx, gdy
  real(c_double), intent(out) :: hgrid(gnx * gny)
  call depth_grid(n, x, y, vol, rad, kernel_id, gx0, gy0, gdx, gdy, gnx, gny, hgrid)
end subroutine depth_on_grid

!> Bed-normal thickness on the grid gx x gy (uniform steps gdx, gdy): the depth sum times
!> cos(theta) of the DEM wherever there is mass and the grid point lies on the DEM.
subroutine thickness_on_grid(n, x, y, vol, rad, kernel_id, gnx, gny, gx, gy, gdx, gdy, &
                             nx, ny, x0, y0, dx, dy, zx, zy, hgrid)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_depth, only: depth_grid, box_to_thickness
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, kernel_id, gnx, gny, nx, ny
  real(c_double), intent(in) :: x(n), y(n), vol(n), rad(n), gx(gnx), gy(gny), gdx, gdy
  real(c_double), intent(in) :: x0, y0, dx, dy, zx(nx * ny), zy(nx * ny)
  real(c_double), intent(out) :: hgrid(gnx * gny)
  if (gnx < 1 .or. gny < 1) return     ! no grid point (gx(1), gy(1) would be read out of bounds)
  call depth_grid(n, x, y, vol, rad, kernel_id, gx(1), gy(1), gdx, gdy, gnx, gny, hgrid)
  call box_to_thickness(gnx, gny, gx, gy, 1, gnx, 1, gny, nx, ny, x0, y0, dx, dy, zx, zy, hgrid)
end subroutine thickness_on_grid

!> The hazard maps' three fields on the grid gx x gy in one kernel pass: the bed-normal thickness
!> (thickness_on_grid's), the vertical depth (depth_on_grid's) and the depth sum with the weights vs
!> in place of the volumes (depth_on_grid's with volume vs), each equal to those bit for bit.
subroutine map_fields_on_grid(n, x, y, vol, vs, rad, kernel_id, gnx, gny, gx, gy, gdx, gdy, &
                              nx, ny, x0, y0, dx, dy, zx, zy, thick, depth, flux)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_depth, only: depth_pair_grid, box_to_thickness
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, kernel_id, gnx, gny, nx, ny
  real(c_double), intent(in) :: x(n), y(n), vol(n), vs(n), rad(n), gx(gnx), gy(gny), gdx, gdy
  real(c_double), intent(in) :: x0, y0, dx, dy, zx(nx * ny), zy(nx * ny)
  real(c_double), intent(out) :: thick(gnx * gny), depth(gnx * gny), flux(gnx * gny)
  if (gnx < 1 .or. gny < 1) return     ! no grid point (gx(1), gy(1) would be read out of bounds)
  call depth_pair_grid(n, x, y, vol, vs, rad, kernel_id, gx(1), gy(1), gdx, gdy, gnx, gny, depth, flux)
  thick = depth
  call box_to_thickness(gnx, gny, gx, gy, 1, gnx, 1, gny, nx, ny, x0, y0, dx, dy, zx, zy, thick)
end subroutine map_fields_on_grid

!> Rows c1..c2 (1-based) of thickness_on_grid's field, equal to them bit for bit (the same sums
!> in the same order), flattened a + (c - c1) gnx: a profile without the whole field.
subroutine thickness_on_rows(n, x, y, vol, rad, kernel_id, gnx, gny, gx, gy, gdx, gdy, c1, c2, &
                             nx, ny, x0, y0, dx, dy, zx, zy, hrows)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_depth, only: depth_box, box_to_thickness
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, kernel_id, gnx, gny, c1, c2, nx, ny
  real(c_double), intent(in) :: x(n), y(n), vol(n), rad(n), gx(gnx), gy(gny), gdx, gdy
  real(c_double), intent(in) :: x0, y0, dx, dy, zx(nx * ny), zy(nx * ny)
  real(c_double), intent(out) :: hrows(gnx * (c2 - c1 + 1))
  integer(c_int) :: j
  if (gnx < 1 .or. gny < 1) then       ! no grid point (gx(1), gy(1) would be read out of bounds)
    hrows = 0.0_c_double
    return
  end if
  call depth_box(n, x, y, vol, rad, kernel_id, gx(1), gy(1), gdx, gdy, gnx, gny, 1, gnx, c1, c2, &
                 n, [(j, j = 1, n)], hrows)
  call box_to_thickness(gnx, gny, gx, gy, 1, gnx, c1, c2, nx, ny, x0, y0, dx, dy, zx, zy, hrows)
end subroutine thickness_on_rows

!> The wet region {thickness > thr} of thickness_on_grid's field: its last column a_last and
!> first and last rows c_first, c_last (1-based; 0 when nothing is wet), found without filling
!> the whole field (see sph2d_depth wet_extent) and equal to scanning it.
subroutine thickness_wet_extent(n, x, y, vol, rad, kernel_id, gnx, gny, gx, gy, gdx, gdy, &
                                nx, ny, x0, y0, dx, dy, zx, zy, thr, a_last, c_first, c_last)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_depth, only: wet_extent
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, kernel_id, gnx, gny, nx, ny
  real(c_double), intent(in) :: x(n), y(n), vol(n), rad(n), gx(gnx), gy(gny), gdx, gdy
  real(c_double), intent(in) :: x0, y0, dx, dy, zx(nx * ny), zy(nx * ny), thr
  integer(c_int), intent(out) :: a_last, c_first, c_last
  if (gnx < 1 .or. gny < 1) then       ! no grid point, nothing wet (gx(1), gy(1) would be read out of bounds)
    a_last = 0
    c_first = 0
    c_last = 0
    return
  end if
  call wet_extent(n, x, y, vol, rad, kernel_id, gnx, gny, gx, gy, gdx, gdy, &
                  nx, ny, x0, y0, dx, dy, zx, zy, thr, a_last, c_first, c_last)
end subroutine thickness_wet_extent

!> Nodal first and second derivatives of a DEM (flattened i + (j-1)*nx).
subroutine dem_derivatives(nx, ny, dx, dy, z, zx, zy, zxx, zxy, zyy)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_terrain, only: terrain_derivatives
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: nx, ny
  real(c_double), intent(in) :: dx, dy, z(nx * ny)
  real(c_double), intent(out) :: zx(nx * ny), zy(nx * ny), zxx(nx * ny), zxy(nx * ny), zyy(nx * ny)
  call terrain_derivatives(nx, ny, dx, dy, z, zx, zy, zxx, zxy, zyy)
end subroutine dem_derivatives

!> Bilinear DEM samples at m points of dem(nx, ny, ndem) with dem_head (sph2d_layout);
!> outside(p) = 1 where the point is off the DEM.
subroutine dem_sample(nx, ny, ncd, dem, nh, dem_head, m, xp, yp, b, bx, by, bxx, bxy, byy, outside)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_terrain, only: terrain_sample_points
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: nx, ny, ncd, nh, m
  real(c_double), intent(in) :: dem(nx, ny, ncd), dem_head(nh)
  real(c_double), intent(in) :: xp(m), yp(m)
  real(c_double), intent(out) :: b(m), bx(m), by(m), bxx(m), bxy(m), byy(m)
  integer(c_int), intent(out) :: outside(m)
  call terrain_sample_points(nx, ny, dem_head, dem, m, xp, yp, b, bx, by, bxx, bxy, byy, outside)
end subroutine dem_sample

!> Exact basal stress (Pa) of a Herschel-Bulkley/Bingham layer at speed s (m/s), thickness h (m);
!> kc the consistency K (Pa s^n), n_hb the flow index.
subroutine basal_stress(m, s, h, tau_y, kc, n_hb, tau)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_rheology, only: hb_basal_stress
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: m
  real(c_double), intent(in) :: s(m), h(m), tau_y(m), kc(m), n_hb(m)
  real(c_double), intent(out) :: tau(m)
  integer(c_int) :: p
  do p = 1, m
    tau(p) = hb_basal_stress(s(p), h(p), tau_y(p), kc(p), n_hb(p))
  end do
end subroutine basal_stress

!> Backward-Euler friction update of the along-bed speed (see sph2d_rheology).
subroutine friction_step(m, s_star, h, gain, tau_y, kc, n_hb, tau_c, c_t, s_new, tau_b)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_rheology, only: friction_update_many, friction_lanes
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: m
  real(c_double), intent(in) :: s_star(m), h(m), gain(m), tau_y(m), kc(m), n_hb(m), tau_c(m), c_t(m)
  real(c_double), intent(out) :: s_new(m), tau_b(m)
  integer(c_int) :: p, e
  ! in chunks, as the step calls it
  do p = 1, m, friction_lanes
    e = min(m, p + friction_lanes - 1)
    call friction_update_many(e - p + 1, s_star(p:e), h(p:e), gain(p:e), tau_y(p:e), kc(p:e), n_hb(p:e), &
                              tau_c(p:e), c_t(p:e), s_new(p:e), tau_b(p:e))
  end do
end subroutine friction_step

!> Threads an OpenMP loop of the core would use now (1 when built without OpenMP).
subroutine openmp_threads(nt)
  use, intrinsic :: iso_c_binding, only: c_int
  !$ use omp_lib, only: omp_get_max_threads
  implicit none
  !f2py threadsafe
  integer(c_int), intent(out) :: nt
  nt = 1
  !$ nt = omp_get_max_threads()
end subroutine openmp_threads

!> The core's constants, for Python to read rather than repeat (pysph2d.core): the lower bound
!> of the grad-h factor Omega, the kernel ids, and the particle count below which loops are serial.
subroutine core_constants(omega_min_out, kernel_cubic_out, kernel_wendland_out, omp_min_n_out)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_kinds, only: omega_min, omp_min_n
  use sph2d_kernels, only: kernel_cubic, kernel_wendland
  implicit none
  !f2py threadsafe
  real(c_double), intent(out) :: omega_min_out
  integer(c_int), intent(out) :: kernel_cubic_out, kernel_wendland_out, omp_min_n_out
  omega_min_out = omega_min
  kernel_cubic_out = kernel_cubic
  kernel_wendland_out = kernel_wendland
  omp_min_n_out = omp_min_n
end subroutine core_constants

!> The packed arrays' layout (sph2d_layout), for Python to read rather than repeat
!> (pysph2d.core Q, AUX, PAR, DEM_FIELD, DEM_HEAD): widths(1:5) the widths nq, naux, npar, ndem,
!> nhead, and per array its column names in index order, separated by spaces.
subroutine core_layout(widths, q_cols, aux_cols, par_cols, dem_cols, head_cols)
  use, intrinsic :: iso_c_binding, only: c_int
  use sph2d_layout, only: nq, naux, npar, ndem, nhead, q_names, aux_names, par_names, dem_names, &
                          head_names, joined
  implicit none
  !f2py threadsafe
  integer(c_int), intent(out) :: widths(5)
  character(len=320), intent(out) :: q_cols, aux_cols, par_cols, dem_cols, head_cols
  widths = [nq, naux, npar, ndem, nhead]
  q_cols = joined(q_names())
  aux_cols = joined(aux_names())
  par_cols = joined(par_names())
  dem_cols = joined(dem_names())
  head_cols = joined(head_names())
end subroutine core_layout

!> Set the OpenMP thread count of the calling thread's later parallel regions (nt >= 1; no-op
!> when built without OpenMP): pysph2d.core's thread control, through the core's own runtime.
subroutine set_openmp_threads(nt)
  use, intrinsic :: iso_c_binding, only: c_int
  !$ use omp_lib, only: omp_set_num_threads
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: nt
  !$ if (nt >= 1) call omp_set_num_threads(nt)
end subroutine set_openmp_threads

!> One explicit step of the depth-integrated SPH model (sph2d_step advance_step), on packed
!> arrays whose columns sph2d_layout names (core_layout): q(n, nq) the state x, y, u, v, radius
!> (updated in place), aux(n, naux) the per-particle inputs, par(npar) the real numerics,
!> dem(nx, ny, ndem) the DEM's nodal fields and dem_head(nhead) its origin and spacing;
!> walls(4 nw) x1, y1, x2, y2 of each segment. threads > 0 sets the OpenMP thread count for this
!> call (0: OMP_NUM_THREADS or all cores). An array of another width: status = (4, which, width).
subroutine sph_step(n, ncq, q, nca, aux, npr, par, nx, ny, ncd, dem, nh, dem_head, nw, walls, kernel_id, threads, &
                    depth, tau_b, dt_limit, speed2_max, status)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_layout, only: nq, naux, npar, ndem, nhead
  use sph2d_step, only: advance_step
  !$ use omp_lib, only: omp_get_max_threads, omp_set_num_threads
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, ncq, nca, npr, nx, ny, ncd, nh, nw, kernel_id, threads
  real(c_double), intent(inout) :: q(n, ncq)
  real(c_double), intent(in) :: aux(n, nca), par(npr), dem(nx, ny, ncd), dem_head(nh), walls(4 * nw)
  real(c_double), intent(out) :: depth(n), tau_b(n), dt_limit, speed2_max
  integer(c_int), intent(out) :: status(3)
  integer(c_int) :: saved
  depth = 0.0_c_double
  tau_b = 0.0_c_double
  dt_limit = 0.0_c_double
  speed2_max = 0.0_c_double
  status = 0
  if (ncq /= nq) status = [4_c_int, 1_c_int, ncq]
  if (nca /= naux) status = [4_c_int, 2_c_int, nca]
  if (npr /= npar) status = [4_c_int, 3_c_int, npr]
  if (ncd /= ndem) status = [4_c_int, 4_c_int, ncd]
  if (nh /= nhead) status = [4_c_int, 5_c_int, nh]
  if (status(1) /= 0) return
  saved = 1
  ! threads > 0: this many OpenMP threads for this call only (the setting is the
  ! calling thread's own and is restored on return); 0: the OpenMP default.
  !$ saved = omp_get_max_threads()
  !$ if (threads > 0) call omp_set_num_threads(threads)
  call advance_step(n, q, aux, par, nx, ny, dem_head, dem, nw, walls, kernel_id, &
                    depth, tau_b, dt_limit, speed2_max, status)
  !$ if (threads > 0) call omp_set_num_threads(saved)
end subroutine sph_step
