!! sph2d_walls: fixed vertical walls, as line segments in plan view, that are
!! frictionless and impermeable. walls(4*(w-1)+1:4*w) = x1, y1, x2, y2 in m.
!!
!! wall_contact is the wall reaction: applied to the kicked velocity BEFORE the
!! basal friction, it removes the velocity component into any wall the drift
!! would cross, so a column pressed against a wall by its own pressure is held
!! by the wall and the yield stress sees only the along-wall push (it can stop).
!! wall_reflect, after the drift, is the safety net for what wall_contact cannot
!! prevent (two non-orthogonal walls at a corner): the particle is mirrored back
!! across the wall line and its normal velocity is removed (inelastic).
!! The kernel sums see the walls through mirror particles (sph2d_ghosts, which
!! uses wall_frame); this module is the kinematic constraint only.
module sph2d_walls
  use sph2d_kinds, only: dp, ip
  implicit none
  private
  public :: wall_contact, wall_reflect, wall_frame

contains

  !> Unit normal (nx, ny) and length of wall w; len = 0 for a degenerate segment.
  pure subroutine wall_frame(w, walls, nw, ax, ay, bx, by, nx, ny, len)
    integer(ip), intent(in) :: w, nw
    real(dp), intent(in) :: walls(4 * nw)
    real(dp), intent(out) :: ax, ay, bx, by, nx, ny, len
    ax = walls(4 * w - 3)
    ay = walls(4 * w - 2)
    bx = walls(4 * w - 1)
    by = walls(4 * w)
    len = sqrt((bx - ax)**2 + (by - ay)**2)
    nx = 0.0_dp
    ny = 0.0_dp
    if (len > 0.0_dp) then
      nx = -(by - ay) / len
      ny = (bx - ax) / len
    end if
  end subroutine wall_frame

  !> hit: the path from (x0, y0) to (x1, y1) crosses wall segment w (or ends
  !> on its line from one side); d0, d1 are the signed distances of the ends.
  pure subroutine crosses(w, walls, nw, x0, y0, x1, y1, hit, d0, d1, nx, ny)
    integer(ip), intent(in) :: w, nw
    real(dp), intent(in) :: walls(4 * nw), x0, y0, x1, y1
    logical, intent(out) :: hit
    real(dp), intent(out) :: d0, d1, nx, ny
    real(dp) :: ax, ay, bx, by, len, t, ix, iy
    hit = .false.
    call wall_frame(w, walls, nw, ax, ay, bx, by, nx, ny, len)
    d0 = 0.0_dp
    d1 = 0.0_dp
    if (len <= 0.0_dp) return
    d0 = (x0 - ax) * nx + (y0 - ay) * ny
    d1 = (x1 - ax) * nx + (y1 - ay) * ny
    if (d0 * d1 > 0.0_dp .or. d0 == d1) return
    t = d0 / (d0 - d1)
    ix = x0 + t * (x1 - x0)
    iy = y0 + t * (y1 - y0)
    t = ((ix - ax) * (bx - ax) + (iy - ay) * (by - ay)) / (len * len)
    hit = t >= 0.0_dp .and. t <= 1.0_dp
  end subroutine crosses

  !> The wall reaction on a kicked velocity: remove the component into every
  !> wall that the drift over dt would cross.
  pure subroutine wall_contact(nw, walls, x, y, dt, u, v)
    integer(ip), intent(in) :: nw
    real(dp), intent(in) :: walls(4 * nw), x, y, dt
    real(dp), intent(inout) :: u, v
    integer(ip) :: w
    real(dp) :: d0, d1, nx, ny, un
    logical :: hit
    do w = 1, nw
      call crosses(w, walls, nw, x, y, x + dt * u, y + dt * v, hit, d0, d1, nx, ny)
      if (.not. hit) cycle
      un = u * nx + v * ny
      u = u - un * nx
      v = v - un * ny
    end do
  end subroutine wall_contact

  !> After the drift from (x0, y0): mirror a particle that crossed a wall back
  !> across its line and remove its normal velocity.
  pure subroutine wall_reflect(nw, walls, x0, y0, x, y, u, v)
    integer(ip), intent(in) :: nw
    real(dp), intent(in) :: walls(4 * nw), x0, y0
    real(dp), intent(inout) :: x, y, u, v
    integer(ip) :: w
    real(dp) :: d0, d1, nx, ny, un
    logical :: hit
    do w = 1, nw
      call crosses(w, walls, nw, x0, y0, x, y, hit, d0, d1, nx, ny)
      if (.not. hit) cycle
      if (d0 == 0.0_dp) then
        x = x0
        y = y0
      else
        x = x - 2.0_dp * d1 * nx
        y = y - 2.0_dp * d1 * ny
      end if
      un = u * nx + v * ny
      u = u - un * nx
      v = v - un * ny
    end do
  end subroutine wall_reflect

end module sph2d_walls
