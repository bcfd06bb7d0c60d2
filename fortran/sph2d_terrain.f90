!! sph2d_terrain: a DEM on a regular grid (elevation b(x, y), m).
!! Nodes (i, j), i = 1..nx along x, j = 1..ny along y, at x0 + (i-1) dx,
!! y0 + (j-1) dy; arrays are flattened with k = i + (j-1) nx.
!! Nodal first and second derivatives come from central differences
!! (one-sided first, zero second derivatives on the boundary rows); every
!! field is then interpolated bilinearly, so slope and curvature vary
!! continuously inside a cell. Unit upward normal n = (-bx, -by, 1)/sqrt(1+|grad b|^2).
!! Inside the core a DEM is a dem_grid: the header and a view of the caller's packed fields
!! (nx*ny, ndem) with the columns of sph2d_layout, bound without a copy (dem_bind).
module sph2d_terrain
  use sph2d_kinds, only: dp, ip
  use sph2d_layout, only: ndem, nhead, idem_z, idem_zx, idem_zy, idem_zxx, idem_zxy, idem_zyy, &
                          ihead_x0, ihead_y0, ihead_dx, ihead_dy
  implicit none
  private
  public :: dem_grid, dem_bind, terrain_derivatives, terrain_sample, terrain_slope, terrain_sample_points, terrain_cos

  !> A DEM: nx by ny nodes at (x0 + (i-1) dx, y0 + (j-1) dy) and their fields f(i + (j-1) nx, idem_*)
  !> (elevation and its nodal derivatives). f points at the array given to dem_bind, so it is
  !> valid while that array is; the core builds one per call.
  type :: dem_grid
    integer(ip) :: nx = 1, ny = 1
    real(dp) :: x0 = 0.0_dp, y0 = 0.0_dp, dx = 1.0_dp, dy = 1.0_dp
    real(dp), pointer, contiguous :: f(:, :) => null()
  end type dem_grid

contains

  !> The dem_grid of packed fields (nx*ny, ndem) and a header (x0, y0, dx, dy) (sph2d_layout).
  !> The caller's fields must have the target attribute for dem to outlive this call.
  subroutine dem_bind(nx, ny, head, fields, dem)
    integer(ip), intent(in) :: nx, ny
    real(dp), intent(in) :: head(nhead)
    real(dp), intent(in), target :: fields(nx * ny, ndem)
    type(dem_grid), intent(out) :: dem
    dem%nx = nx
    dem%ny = ny
    dem%x0 = head(ihead_x0)
    dem%y0 = head(ihead_y0)
    dem%dx = head(ihead_dx)
    dem%dy = head(ihead_dy)
    dem%f => fields
  end subroutine dem_bind

  !! Nodal derivatives of the DEM by central differences.
  pure subroutine terrain_derivatives(nx, ny, dx, dy, z, zx, zy, zxx, zxy, zyy)
    integer(ip), intent(in) :: nx, ny
    real(dp), intent(in) :: dx, dy, z(nx * ny)
    real(dp), intent(out) :: zx(nx * ny), zy(nx * ny), zxx(nx * ny), zxy(nx * ny), zyy(nx * ny)
    integer(ip) :: i, j, ip1, im1, jp1, jm1
    do j = 1, ny
      jp1 = min(j + 1, ny)
      jm1 = max(j - 1, 1_ip)
      do i = 1, nx
        ip1 = min(i + 1, nx)
        im1 = max(i - 1, 1_ip)
        zx(at(i, j)) = diff(z(at(ip1, j)), z(at(im1, j)), ip1 - im1, dx)
        zy(at(i, j)) = diff(z(at(i, jp1)), z(at(i, jm1)), jp1 - jm1, dy)
        zxx(at(i, j)) = 0.0_dp
        zyy(at(i, j)) = 0.0_dp
        zxy(at(i, j)) = 0.0_dp
        if (ip1 - im1 == 2) zxx(at(i, j)) = (z(at(ip1, j)) - 2.0_dp * z(at(i, j)) + z(at(im1, j))) / (dx * dx)
        if (jp1 - jm1 == 2) zyy(at(i, j)) = (z(at(i, jp1)) - 2.0_dp * z(at(i, j)) + z(at(i, jm1))) / (dy * dy)
        if (ip1 - im1 == 2 .and. jp1 - jm1 == 2) then
          zxy(at(i, j)) = (z(at(ip1, jp1)) - z(at(ip1, jm1)) - z(at(im1, jp1)) + z(at(im1, jm1))) &
                          / (4.0_dp * dx * dy)
        end if
      end do
    end do
  contains
    pure integer(ip) function at(ii, jj)
      integer(ip), intent(in) :: ii, jj
      at = ii + (jj - 1) * nx
    end function at
    pure real(dp) function diff(a, b, span, h)
      real(dp), intent(in) :: a, b, h
      integer(ip), intent(in) :: span
      diff = 0.0_dp
      if (span > 0) diff = (a - b) / (real(span, dp) * h)
    end function diff
  end subroutine terrain_derivatives

  !! The bilinear stencil of a point: node indices k and weights w (00, 10, 01, 11);
  !! inside = .false. when the point lies outside the DEM (it is then clamped).
  pure subroutine terrain_stencil(nx, ny, x0, y0, dx, dy, xp, yp, k, w, inside)
    integer(ip), intent(in) :: nx, ny
    real(dp), intent(in) :: x0, y0, dx, dy, xp, yp
    integer(ip), intent(out) :: k(4)
    real(dp), intent(out) :: w(4)
    logical, intent(out) :: inside
    real(dp) :: fx, fy, tol
    integer(ip) :: i, j
    fx = (xp - x0) / dx
    fy = (yp - y0) / dy
    tol = 1.0e-9_dp
    inside = fx >= -tol .and. fy >= -tol .and. fx <= real(nx - 1, dp) + tol .and. fy <= real(ny - 1, dp) + tol
    fx = min(max(fx, 0.0_dp), real(nx - 1, dp))
    fy = min(max(fy, 0.0_dp), real(ny - 1, dp))
    i = min(int(fx), max(nx - 2, 0_ip)) + 1
    j = min(int(fy), max(ny - 2, 0_ip)) + 1
    fx = fx - real(i - 1, dp)
    fy = fy - real(j - 1, dp)
    k(1) = i + (j - 1) * nx
    k(2) = min(i + 1, nx) + (j - 1) * nx
    k(3) = i + (min(j + 1, ny) - 1) * nx
    k(4) = min(i + 1, nx) + (min(j + 1, ny) - 1) * nx
    w(1) = (1.0_dp - fx) * (1.0_dp - fy)
    w(2) = fx * (1.0_dp - fy)
    w(3) = (1.0_dp - fx) * fy
    w(4) = fx * fy
  end subroutine terrain_stencil

  !! A nodal field interpolated with a stencil (in the fixed order 00, 10, 01, 11).
  pure real(dp) function stencil_value(f, k, w)
    real(dp), intent(in) :: f(:), w(4)
    integer(ip), intent(in) :: k(4)
    stencil_value = w(1) * f(k(1)) + w(2) * f(k(2)) + w(3) * f(k(3)) + w(4) * f(k(4))
  end function stencil_value

  !! Bilinear samples of b and its derivatives at one point; inside = .false.
  !! when the point lies outside the DEM (the samples are then clamped).
  pure subroutine terrain_sample(dem, xp, yp, b, bx, by, bxx, bxy, byy, inside)
    type(dem_grid), intent(in) :: dem
    real(dp), intent(in) :: xp, yp
    real(dp), intent(out) :: b, bx, by, bxx, bxy, byy
    logical, intent(out) :: inside
    integer(ip) :: k(4)
    real(dp) :: w(4)
    call terrain_stencil(dem%nx, dem%ny, dem%x0, dem%y0, dem%dx, dem%dy, xp, yp, k, w, inside)
    b = stencil_value(dem%f(:, idem_z), k, w)
    bx = stencil_value(dem%f(:, idem_zx), k, w)
    by = stencil_value(dem%f(:, idem_zy), k, w)
    bxx = stencil_value(dem%f(:, idem_zxx), k, w)
    bxy = stencil_value(dem%f(:, idem_zxy), k, w)
    byy = stencil_value(dem%f(:, idem_zyy), k, w)
  end subroutine terrain_sample

  !! The bilinear slope alone at one point (the bx, by of terrain_sample; clamped off the DEM).
  pure subroutine terrain_slope(dem, xp, yp, bx, by)
    type(dem_grid), intent(in) :: dem
    real(dp), intent(in) :: xp, yp
    real(dp), intent(out) :: bx, by
    integer(ip) :: k(4)
    real(dp) :: w(4)
    logical :: inside
    call terrain_stencil(dem%nx, dem%ny, dem%x0, dem%y0, dem%dx, dem%dy, xp, yp, k, w, inside)
    bx = stencil_value(dem%f(:, idem_zx), k, w)
    by = stencil_value(dem%f(:, idem_zy), k, w)
  end subroutine terrain_slope

  !! terrain_sample at m points of packed fields (nx*ny, ndem) with a header (sph2d_layout);
  !! outside(p) = 1 where point p is off the DEM.
  subroutine terrain_sample_points(nx, ny, head, fields, m, xp, yp, b, bx, by, bxx, bxy, byy, outside)
    integer(ip), intent(in) :: nx, ny, m
    real(dp), intent(in) :: head(nhead)
    real(dp), intent(in), target :: fields(nx * ny, ndem)
    real(dp), intent(in) :: xp(m), yp(m)
    real(dp), intent(out) :: b(m), bx(m), by(m), bxx(m), bxy(m), byy(m)
    integer(ip), intent(out) :: outside(m)
    type(dem_grid) :: dem
    integer(ip) :: p
    logical :: inside
    call dem_bind(nx, ny, head, fields, dem)
    do p = 1, m
      call terrain_sample(dem, xp(p), yp(p), b(p), bx(p), by(p), bxx(p), bxy(p), byy(p), inside)
      outside(p) = merge(0_ip, 1_ip, inside)
    end do
  end subroutine terrain_sample_points

  !! cos of the bed inclination at one point, 1/sqrt(1 + |grad b|^2), from the
  !! bilinear gradient (the same numbers terrain_sample gives).
  pure real(dp) function terrain_cos(nx, ny, x0, y0, dx, dy, zx, zy, xp, yp)
    integer(ip), intent(in) :: nx, ny
    real(dp), intent(in) :: x0, y0, dx, dy, zx(nx * ny), zy(nx * ny), xp, yp
    integer(ip) :: k(4)
    real(dp) :: w(4), bx, by
    logical :: inside
    call terrain_stencil(nx, ny, x0, y0, dx, dy, xp, yp, k, w, inside)
    bx = stencil_value(zx, k, w)
    by = stencil_value(zy, k, w)
    terrain_cos = 1.0_dp / sqrt(1.0_dp + bx * bx + by * by)
  end function terrain_cos

end module sph2d_terrain
