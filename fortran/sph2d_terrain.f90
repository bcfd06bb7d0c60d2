!! sph2d_terrain: a DEM on a regular grid (elevation b(x, y), m).
!! Nodes (i, j), i = 1..nx along x, j = 1..ny along y, at x0 + (i-1) dx,
!! y0 + (j-1) dy; arrays are flattened with k = i + (j-1) nx.
!! Nodal first and second derivatives come from central differences
!! (one-sided first, zero second derivatives on the boundary rows); every
!! field is then interpolated bilinearly, so slope and curvature vary
!! continuously inside a cell. Unit upward normal n = (-bx, -by, 1)/sqrt(1+|grad b|^2).
module sph2d_terrain
  use sph2d_kinds, only: dp, ip
  implicit none
  private
  public :: terrain_derivatives, terrain_sample

contains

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

  !! Bilinear samples of b and its derivatives at one point; inside = .false.
  !! when the point lies outside the DEM (the samples are then clamped).
  pure subroutine terrain_sample(nx, ny, x0, y0, dx, dy, z, zx, zy, zxx, zxy, zyy, &
                                 xp, yp, b, bx, by, bxx, bxy, byy, inside)
    integer(ip), intent(in) :: nx, ny
    real(dp), intent(in) :: x0, y0, dx, dy
    real(dp), intent(in) :: z(nx * ny), zx(nx * ny), zy(nx * ny), zxx(nx * ny), zxy(nx * ny), zyy(nx * ny)
    real(dp), intent(in) :: xp, yp
    real(dp), intent(out) :: b, bx, by, bxx, bxy, byy
    logical, intent(out) :: inside
    real(dp) :: fx, fy, w00, w10, w01, w11, tol
    integer(ip) :: i, j, k00, k10, k01, k11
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
    k00 = i + (j - 1) * nx
    k10 = min(i + 1, nx) + (j - 1) * nx
    k01 = i + (min(j + 1, ny) - 1) * nx
    k11 = min(i + 1, nx) + (min(j + 1, ny) - 1) * nx
    w00 = (1.0_dp - fx) * (1.0_dp - fy)
    w10 = fx * (1.0_dp - fy)
    w01 = (1.0_dp - fx) * fy
    w11 = fx * fy
    b = w00 * z(k00) + w10 * z(k10) + w01 * z(k01) + w11 * z(k11)
    bx = w00 * zx(k00) + w10 * zx(k10) + w01 * zx(k01) + w11 * zx(k11)
    by = w00 * zy(k00) + w10 * zy(k10) + w01 * zy(k01) + w11 * zy(k11)
    bxx = w00 * zxx(k00) + w10 * zxx(k10) + w01 * zxx(k01) + w11 * zxx(k11)
    bxy = w00 * zxy(k00) + w10 * zxy(k10) + w01 * zxy(k01) + w11 * zxy(k11)
    byy = w00 * zyy(k00) + w10 * zyy(k10) + w01 * zyy(k01) + w11 * zyy(k11)
  end subroutine terrain_sample

end module sph2d_terrain
