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

!> Number of neighbours (self included) within radius, by the cell-linked list: cell by cell
!> (the block's slot ranges found once per cell), over positions sorted by cell (contiguous).
subroutine neighbour_counts(n, x, y, radius, per_x0, per_lx, per_y0, per_ly, counts, ierr)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_neighbours, only: cell_grid, grid_build, grid_ranges, max_ranges
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n
  real(c_double), intent(in) :: x(n), y(n), radius, per_x0, per_lx, per_y0, per_ly
  integer(c_int), intent(out) :: counts(n), ierr
  type(cell_grid) :: grid
  integer(c_int) :: c, i, j, b, nr, cnt, jlo(max_ranges), jhi(max_ranges)
  real(c_double) :: sx(max_ranges), sy(max_ranges), dx, dy
  real(c_double), allocatable :: xs(:), ys(:)
  counts = 0
  call grid_build(n, x, y, radius, per_x0, per_lx, per_y0, per_ly, grid, ierr)
  if (ierr /= 0) return
  allocate(xs(n), ys(n))
  xs = x(grid%order)
  ys = y(grid%order)
  do c = 1, size(grid%start) - 1
    if (grid%start(c + 1) == grid%start(c)) cycle
    call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
    do i = grid%start(c), grid%start(c + 1) - 1
      cnt = 0
      do b = 1, nr
        do j = jlo(b), jhi(b)
          dx = xs(i) - (xs(j) + sx(b))
          dy = ys(i) - (ys(j) + sy(b))
          cnt = cnt + merge(1_c_int, 0_c_int, dx * dx + dy * dy < radius * radius)
        end do
      end do
      counts(grid%order(i)) = cnt
    end do
  end do
end subroutine neighbour_counts

!> Vertical depth H_i = sum_j V_j W(r_ij, R_i) at the particles (m).
subroutine depth_sum(n, x, y, vol, rad, kernel_id, per_x0, per_lx, per_y0, per_ly, depth, ierr)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_neighbours, only: cell_grid, grid_build
  use sph2d_depth, only: depth_omega_sorted
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, kernel_id
  real(c_double), intent(in) :: x(n), y(n), vol(n), rad(n), per_x0, per_lx, per_y0, per_ly
  real(c_double), intent(out) :: depth(n)
  integer(c_int), intent(out) :: ierr
  type(cell_grid) :: grid
  real(c_double), allocatable :: hs(:), om(:), sx(:), sy(:), sc(:)
  logical, allocatable :: clipped(:)
  depth = 0.0_c_double
  if (n == 0) then
    ierr = 0
    return
  end if
  call grid_build(n, x, y, maxval(rad), per_x0, per_lx, per_y0, per_ly, grid, ierr, rad)
  if (ierr /= 0) return
  allocate(hs(n), om(n), clipped(n), sx(n), sy(n), sc(n))
  clipped = .false.
  sx = 0.0_c_double
  sy = 0.0_c_double
  sc = -1.0_c_double
  ! the step's depth sum (with a fixed radius: no Omega, no walls), the same pairs in the same order
  call depth_omega_sorted(n, x(grid%order), y(grid%order), vol(grid%order), rad(grid%order), clipped, .false., &
                          kernel_id, grid, 0.1_c_double, n, sx, sy, sc, hs, om)
  depth(grid%order) = hs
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
  call depth_grid(n, x, y, vol, rad, kernel_id, gx(1), gy(1), gdx, gdy, gnx, gny, hgrid)
  call box_to_thickness(gnx, gny, gx, gy, 1, gnx, 1, gny, nx, ny, x0, y0, dx, dy, zx, zy, hgrid)
end subroutine thickness_on_grid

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

!> Bilinear DEM samples at m points; outside(p) = 1 where the point is off the DEM.
subroutine dem_sample(nx, ny, x0, y0, dx, dy, z, zx, zy, zxx, zxy, zyy, m, xp, yp, &
                      b, bx, by, bxx, bxy, byy, outside)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_terrain, only: terrain_sample
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: nx, ny, m
  real(c_double), intent(in) :: x0, y0, dx, dy
  real(c_double), intent(in) :: z(nx * ny), zx(nx * ny), zy(nx * ny), zxx(nx * ny), zxy(nx * ny), zyy(nx * ny)
  real(c_double), intent(in) :: xp(m), yp(m)
  real(c_double), intent(out) :: b(m), bx(m), by(m), bxx(m), bxy(m), byy(m)
  integer(c_int), intent(out) :: outside(m)
  integer(c_int) :: p
  logical :: inside
  do p = 1, m
    call terrain_sample(nx, ny, x0, y0, dx, dy, z, zx, zy, zxx, zxy, zyy, xp(p), yp(p), &
                        b(p), bx(p), by(p), bxx(p), bxy(p), byy(p), inside)
    outside(p) = merge(0_c_int, 1_c_int, inside)
  end do
end subroutine dem_sample

!> Exact basal stress (Pa) of a Herschel-Bulkley/Bingham layer at speed s (m/s), thickness h (m).
subroutine basal_stress(m, s, h, tau_y, k, n_hb, tau)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_rheology, only: bingham_basal_stress
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: m
  real(c_double), intent(in) :: s(m), h(m), tau_y(m), k(m), n_hb(m)
  real(c_double), intent(out) :: tau(m)
  integer(c_int) :: p
  do p = 1, m
    tau(p) = bingham_basal_stress(s(p), h(p), tau_y(p), k(p), n_hb(p))
  end do
end subroutine basal_stress

!> Backward-Euler friction update of the along-bed speed (see sph2d_rheology).
subroutine friction_step(m, s_star, h, gain, tau_y, k, n_hb, tau_c, c_t, s_new, tau_b)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_rheology, only: friction_update
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: m
  real(c_double), intent(in) :: s_star(m), h(m), gain(m), tau_y(m), k(m), n_hb(m), tau_c(m), c_t(m)
  real(c_double), intent(out) :: s_new(m), tau_b(m)
  integer(c_int) :: p
  do p = 1, m
    call friction_update(s_star(p), h(p), gain(p), tau_y(p), k(p), n_hb(p), tau_c(p), c_t(p), s_new(p), tau_b(p))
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

!> One explicit step of the depth-integrated SPH model (see sph2d_step); threads > 0 sets the
!> OpenMP thread count for this call (0: OMP_NUM_THREADS or all cores).
subroutine sph_step(n, x, y, u, v, vol, rad, rad0, tau_y, visc, hb_n, tan_phi, xi_inv, ax_extra, ay_extra, &
                    nx, ny, dem_x0, dem_y0, dem_dx, dem_dy, z, zx, zy, zxx, zxy, zyy, &
                    nw, walls, kernel_id, smoothing_k, rad_lo, rad_hi, gravity, density, dt, av_alpha, av_beta, &
                    per_x0, per_lx, per_y0, per_ly, threads, depth, tau_b, dt_limit, speed2_max, status)
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  use sph2d_step, only: advance_step
  !$ use omp_lib, only: omp_get_max_threads, omp_set_num_threads
  implicit none
  !f2py threadsafe
  integer(c_int), intent(in) :: n, nx, ny, nw, kernel_id
  real(c_double), intent(inout) :: x(n), y(n), u(n), v(n)
  real(c_double), intent(inout) :: rad(n)
  real(c_double), intent(in) :: vol(n), rad0(n), tau_y(n), visc(n), hb_n(n), tan_phi(n), xi_inv(n)
  real(c_double), intent(in) :: smoothing_k, rad_lo, rad_hi
  real(c_double), intent(in) :: ax_extra(n), ay_extra(n)
  real(c_double), intent(in) :: dem_x0, dem_y0, dem_dx, dem_dy
  real(c_double), intent(in) :: z(nx * ny), zx(nx * ny), zy(nx * ny), zxx(nx * ny), zxy(nx * ny), zyy(nx * ny)
  real(c_double), intent(in) :: walls(4 * nw)
  real(c_double), intent(in) :: gravity, density, dt, av_alpha, av_beta, per_x0, per_lx, per_y0, per_ly
  integer(c_int), intent(in) :: threads
  real(c_double), intent(out) :: depth(n), tau_b(n), dt_limit, speed2_max
  integer(c_int), intent(out) :: status(3)
  integer(c_int) :: saved
  saved = 1
  ! threads > 0: this many OpenMP threads for this call only (the setting is the
  ! calling thread's own and is restored on return); 0: the OpenMP default.
  !$ saved = omp_get_max_threads()
  !$ if (threads > 0) call omp_set_num_threads(threads)
  call advance_step(n, x, y, u, v, vol, rad, rad0, tau_y, visc, hb_n, tan_phi, xi_inv, ax_extra, ay_extra, &
                    nx, ny, dem_x0, dem_y0, dem_dx, dem_dy, z, zx, zy, zxx, zxy, zyy, &
                    nw, walls, kernel_id, smoothing_k, rad_lo, rad_hi, gravity, density, dt, av_alpha, av_beta, &
                    per_x0, per_lx, per_y0, per_ly, depth, tau_b, dt_limit, speed2_max, status)
  !$ if (threads > 0) call omp_set_num_threads(saved)
end subroutine sph_step
