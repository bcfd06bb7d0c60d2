!! sph2d_walls: fixed or moving vertical walls, as line segments in plan view.
!! A particle whose drift crosses a segment is mirrored back across the wall
!! line and its velocity component normal to the wall is reversed (a
!! frictionless, elastic wall). walls(4*(w-1)+1:4*w) = x1, y1, x2, y2 in m.
module sph2d_walls
  use sph2d_kinds, only: dp, ip
  implicit none
  private
  public :: wall_reflect

contains

  pure subroutine wall_reflect(nw, walls, x0, y0, x, y, u, v)
    integer(ip), intent(in) :: nw
    real(dp), intent(in) :: walls(4 * nw), x0, y0
    real(dp), intent(inout) :: x, y, u, v
    integer(ip) :: w
    real(dp) :: ax, ay, bx, by, nx, ny, len, d0, d1, t, ix, iy, un
    do w = 1, nw
      ax = walls(4 * w - 3)
      ay = walls(4 * w - 2)
      bx = walls(4 * w - 1)
      by = walls(4 * w)
      len = sqrt((bx - ax)**2 + (by - ay)**2)
      if (len <= 0.0_dp) cycle
      nx = -(by - ay) / len
      ny = (bx - ax) / len
      d0 = (x0 - ax) * nx + (y0 - ay) * ny
      d1 = (x - ax) * nx + (y - ay) * ny
      if (d0 * d1 > 0.0_dp .or. d0 == d1) cycle
      ! crossing point along the segment
      t = d0 / (d0 - d1)
      ix = x0 + t * (x - x0)
      iy = y0 + t * (y - y0)
      t = ((ix - ax) * (bx - ax) + (iy - ay) * (by - ay)) / (len * len)
      if (t < 0.0_dp .or. t > 1.0_dp) cycle
      x = x - 2.0_dp * d1 * nx
      y = y - 2.0_dp * d1 * ny
      if (d0 == 0.0_dp) then
        x = x0
        y = y0
      end if
      un = u * nx + v * ny
      u = u - 2.0_dp * un * nx
      v = v - 2.0_dp * un * ny
    end do
  end subroutine wall_reflect

end module sph2d_walls
