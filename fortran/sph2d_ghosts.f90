!! sph2d_ghosts: mirror (ghost) particles that let the kernel sums see the walls.
!!
!! Method: for every wall segment w and every particle p closer than rcut to its line
!! whose foot lies on the segment, a ghost at the mirror point x_p - 2 d_p n_w with the
!! mirrored velocity u_p - 2 (u_p.n_w) n_w; at a right-angle corner (two segments
!! sharing an end point, normals orthogonal) a ghost at the point reflection 2c - x_p,
!! velocity -u_p, for the particles within rcut of the corner whose feet lie on both
!! segments (the double mirror, which fills the quadrant the two single mirrors leave
!! empty). A ghost carries its parent's volume, radius, depth, Omega and normal gravity
!! factor (the caller copies them), so the depth sum, Omega, the pressure force and the
!! artificial viscosity of a particle near a wall are those of a column whose
!! neighbourhood is continued symmetrically across the wall.
!! Why mirrors and not a boundary-integral or Shepard correction: for a straight wall
!! the mirror image is exact (zero normal depth gradient and zero normal velocity at the
!! wall: a lake at rest stays at rest, and the depth next to the wall is the interior
!! one), it keeps the pair force antisymmetric between real particles and needs no
!! kernel integrals over cut discs; it is the usual choice for shallow-water SPH
!! (Vacondio et al. 2012). Limits: a ghost only where the parent's foot lies on the
!! segment, so past a free wall end nothing is mirrored; corners other than right
!! angles get no corner ghost; one straight wall should be one segment (collinear
!! pieces would mirror a particle at their joint twice).
!!
!! Visibility: a ghost is seen only from its parent's side of the wall (a half-plane
!! sx x + sy y >= sc stored with it; for a corner ghost, the side of the line through
!! the corner normal to the bisector), so fluid beyond a wall end or behind a wall does
!! not see the mirrors of the fluid in front of it. Real particles carry
!! (sx, sy, sc) = (0, 0, -1): always seen (sph2d_depth, sph2d_momentum).
!!
!! Order: wall by wall, then corner by corner, particles in index order: the ghosts
!! depend on the positions only, not on the thread count.
module sph2d_ghosts
  use sph2d_kinds, only: dp, ip
  use sph2d_walls, only: wall_frame
  implicit none
  private
  public :: wall_ghosts

  !! two segment ends closer than this times the longer segment are one corner point
  real(dp), parameter :: corner_tol = 1.0e-9_dp
  !! normals with |n1.n2| below this make a right-angle corner
  real(dp), parameter :: square_tol = 1.0e-9_dp

contains

  !> The ghosts of the n particles (x, y, u, v) across the nw walls for a kernel reach
  !> rcut: ng of them; the first min(ng, mg) are written (mg = 0: count only).
  !> gx, gy, gu, gv: ghost position and velocity; gp: parent index;
  !> gsx, gsy, gsc: the half-plane gsx x + gsy y >= gsc the ghost is seen from.
  pure subroutine wall_ghosts(n, x, y, u, v, nw, walls, rcut, mg, ng, gx, gy, gu, gv, gp, gsx, gsy, gsc)
    integer(ip), intent(in) :: n, nw, mg
    real(dp), intent(in) :: x(n), y(n), u(n), v(n), walls(4 * nw), rcut
    integer(ip), intent(out) :: ng
    real(dp), intent(inout) :: gx(mg), gy(mg), gu(mg), gv(mg), gsx(mg), gsy(mg), gsc(mg)
    integer(ip), intent(inout) :: gp(mg)
    integer(ip) :: w, w2, p
    real(dp) :: ax, ay, bx, by, nx, ny, len, d, t, s, un, cx, cy, mx, my, mlen
    real(dp) :: ax2, ay2, bx2, by2, nx2, ny2, len2, d2, t2, s2
    logical :: corner
    ng = 0
    do w = 1, nw
      call wall_frame(w, walls, nw, ax, ay, bx, by, nx, ny, len)
      if (len <= 0.0_dp) cycle
      do p = 1, n
        d = (x(p) - ax) * nx + (y(p) - ay) * ny
        if (abs(d) >= rcut) cycle
        t = ((x(p) - ax) * (bx - ax) + (y(p) - ay) * (by - ay)) / (len * len)
        if (t < 0.0_dp .or. t > 1.0_dp) cycle
        ng = ng + 1
        if (ng > mg) cycle
        s = merge(-1.0_dp, 1.0_dp, d < 0.0_dp)
        un = u(p) * nx + v(p) * ny
        gx(ng) = x(p) - 2.0_dp * d * nx
        gy(ng) = y(p) - 2.0_dp * d * ny
        gu(ng) = u(p) - 2.0_dp * un * nx
        gv(ng) = v(p) - 2.0_dp * un * ny
        gp(ng) = p
        gsx(ng) = s * nx
        gsy(ng) = s * ny
        gsc(ng) = s * (ax * nx + ay * ny)
      end do
    end do
    do w = 1, nw
      call wall_frame(w, walls, nw, ax, ay, bx, by, nx, ny, len)
      if (len <= 0.0_dp) cycle
      do w2 = w + 1, nw
        call wall_frame(w2, walls, nw, ax2, ay2, bx2, by2, nx2, ny2, len2)
        if (len2 <= 0.0_dp .or. abs(nx * nx2 + ny * ny2) >= square_tol) cycle
        call shared_end(ax, ay, bx, by, ax2, ay2, bx2, by2, corner_tol * max(len, len2), corner, cx, cy)
        if (.not. corner) cycle
        do p = 1, n
          if ((x(p) - cx)**2 + (y(p) - cy)**2 >= rcut * rcut) cycle
          t = ((x(p) - ax) * (bx - ax) + (y(p) - ay) * (by - ay)) / (len * len)
          t2 = ((x(p) - ax2) * (bx2 - ax2) + (y(p) - ay2) * (by2 - ay2)) / (len2 * len2)
          if (t < 0.0_dp .or. t > 1.0_dp .or. t2 < 0.0_dp .or. t2 > 1.0_dp) cycle
          ng = ng + 1
          if (ng > mg) cycle
          d = (x(p) - ax) * nx + (y(p) - ay) * ny
          d2 = (x(p) - ax2) * nx2 + (y(p) - ay2) * ny2
          s = merge(-1.0_dp, 1.0_dp, d < 0.0_dp)
          s2 = merge(-1.0_dp, 1.0_dp, d2 < 0.0_dp)
          mx = s * nx + s2 * nx2
          my = s * ny + s2 * ny2
          mlen = sqrt(mx * mx + my * my)
          gx(ng) = 2.0_dp * cx - x(p)
          gy(ng) = 2.0_dp * cy - y(p)
          gu(ng) = -u(p)
          gv(ng) = -v(p)
          gp(ng) = p
          gsx(ng) = mx / mlen
          gsy(ng) = my / mlen
          gsc(ng) = (mx * cx + my * cy) / mlen
        end do
      end do
    end do
  end subroutine wall_ghosts

  !> corner: segments a-b and a2-b2 share an end point (within tol); (cx, cy) that point.
  pure subroutine shared_end(ax, ay, bx, by, ax2, ay2, bx2, by2, tol, corner, cx, cy)
    real(dp), intent(in) :: ax, ay, bx, by, ax2, ay2, bx2, by2, tol
    logical, intent(out) :: corner
    real(dp), intent(out) :: cx, cy
    corner = .true.
    if (hypot(ax - ax2, ay - ay2) <= tol .or. hypot(ax - bx2, ay - by2) <= tol) then
      cx = ax
      cy = ay
    else if (hypot(bx - ax2, by - ay2) <= tol .or. hypot(bx - bx2, by - by2) <= tol) then
      cx = bx
      cy = by
    else
      corner = .false.
      cx = 0.0_dp
      cy = 0.0_dp
    end if
  end subroutine shared_end

end module sph2d_ghosts
