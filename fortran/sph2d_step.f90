!! sph2d_step: one explicit step of the depth-integrated SPH model on a DEM.
!!
!! Formulation (documented in README "Model"): particles move in horizontal
!! (plan) coordinates X = (x, y) over the bed z = b(X) with horizontal velocity
!! u; H is the vertical depth by summation, h = H cos(theta) the bed-normal
!! thickness, cos(theta) = 1/sqrt(1+|grad b|^2). With G = I + grad b grad b^T
!! (the metric of the bed) a column constrained to the bed obeys
!!   du/dt = -G^{-1} (g grad b + t) - (u.Hb.u) grad b / (1+|grad b|^2) + a_f + a_extra
!! where t is the internal force of sph2d_momentum built with the normal
!! gravity factor N = (g + u.Hb.u)/(1+|grad b|^2) (= g cos^2 theta on a plane),
!! so that on an incline the drive along the bed is g sin(theta), the pressure
!! is rho g cos(theta) h^2/2 and the normal stress rho g cos(theta) h
!! (Savage-Hutter), for any DEM. a_f is the basal friction, opposite to the
!! along-bed velocity (u, grad b.u), of magnitude tau_b/(rho h).
!!
!! Walls in the sums: mirror particles (sph2d_ghosts) across every wall within the
!! largest kernel radius, appended after the n particles (ghost k > n has parent
!! par(k)) and sorted into the same cell list; they carry the parent's volume,
!! radius, bed data, depth and Omega (copied from the parent's slot after each sum)
!! and the mirrored velocity, and are neighbours only: no sum, no update of their own.
!! They are built from the positions at the start of the step for the radii passed
!! in; a variable R that outgrows that reach makes them again for the new largest R
!! (then the cells are built again and depth and Omega swept again).
!!
!! Time integration: symplectic Euler. Kick with every explicit force, then the
!! wall reaction (sph2d_walls: no velocity into a wall), then the implicit
!! friction update of sph2d_rheology on the along-bed speed, then drift, the
!! wall safety net and periodic wrap.
!!
!! Smoothing length: fixed (smoothing_k = 0) or variable, R_i = k sqrt(A_i) with
!! the plan area A_i = V_i/H_i (Vacondio et al. 2012), clipped to
!! [rad_lo, rad_hi] * rad0. R is made consistent with the current positions at
!! the start of the step: the depth H_i(R_in) with the radii R_in the caller
!! passes gives R = k sqrt(V/H(R_in)) (clipped), and the depth, Omega and forces
!! of the step are computed with that R. Both depth sums run in one pass over the
!! cells, per particle one after the other (sph2d_depth radius_depth_omega_sorted:
!! the same sums as a depth-only sweep followed by depth_omega_sorted). (R lagged
!! by one step, the depth of a step setting R for the next, alone is weakly
!! unstable: a still lattice loses its order at any dt, verification rung `cfl`,
!! part B.) On return rad holds k sqrt(V/H) from the step's depth (at the
!! positions before the drift): the R_in of the next step and the radius of the
!! caller's observables. The grid is built for R_in; it is kept for the forces
!! when its cells cover the new R (grid_refit: only the per-cell reach is reset),
!! else built again for R, and depth and Omega are swept again (depth_omega_sorted)
!! when a new R exceeded the block of its cell or the grid was built again. Every
!! pair within a radius is found either way, so none of this changes a result
!! beyond the summation order.
!!
!! status(1): 0 ok; 1 non-finite value (status(2) particle, status(3) quantity
!! 1 x, 2 y, 3 u, 4 v, 5 depth); 2 particle outside the DEM (status(2));
!! 3 periodic length shorter than twice the kernel radius.
!! speed2_max: the largest u^2 + v^2 after the step (for the caller's speed bound).
!!
!! Speed: one cell-list build (two if a variable R outgrows its cells), one
!! sweep for depth and Omega (with a variable R, in the same pass: the depth with
!! R_in and the new R, the second sum over the pairs kept from the first), one for
!! the forces, and one fused loop for kick, friction, drift, scatter and the
!! finite check; every loop is an OpenMP loop whose per-particle sums do not
!! depend on the thread count.
module sph2d_step
  use sph2d_kinds, only: dp, ip, omp_min_n
  use sph2d_neighbours, only: cell_grid, grid_build, grid_refit
  use sph2d_terrain, only: terrain_sample
  use sph2d_depth, only: depth_omega_sorted, radius_depth_omega_sorted, radius_clipped
  use sph2d_momentum, only: internal_force_sorted
  use sph2d_rheology, only: friction_update
  use sph2d_walls, only: wall_contact, wall_reflect
  use sph2d_ghosts, only: wall_ghosts
  implicit none
  private
  public :: advance_step

contains

  subroutine advance_step(n, x, y, u, v, vol, rad, rad0, tau_y, visc, hb_n, tan_phi, xi_inv, ax_extra, ay_extra, &
                          nx, ny, dem_x0, dem_y0, dem_dx, dem_dy, z, zx, zy, zxx, zxy, zyy, &
                          nw, walls, kernel_id, smoothing_k, rad_lo, rad_hi, gravity, density, dt, av_alpha, av_beta, &
                          per_x0, per_lx, per_y0, per_ly, depth, tau_b, dt_limit, speed2_max, status)
    integer(ip), intent(in) :: n, nx, ny, nw, kernel_id
    real(dp), intent(inout) :: x(n), y(n), u(n), v(n)
    real(dp), intent(inout) :: rad(n)
    real(dp), intent(in) :: vol(n), rad0(n), tau_y(n), visc(n), hb_n(n), tan_phi(n), xi_inv(n)
    real(dp), intent(in) :: smoothing_k, rad_lo, rad_hi
    real(dp), intent(in) :: ax_extra(n), ay_extra(n)
    real(dp), intent(in) :: dem_x0, dem_y0, dem_dx, dem_dy
    real(dp), intent(in) :: z(nx * ny), zx(nx * ny), zy(nx * ny), zxx(nx * ny), zxy(nx * ny), zyy(nx * ny)
    real(dp), intent(in) :: walls(4 * nw)
    real(dp), intent(in) :: gravity, density, dt, av_alpha, av_beta, per_x0, per_lx, per_y0, per_ly
    real(dp), intent(out) :: depth(n), tau_b(n), dt_limit, speed2_max
    integer(ip), intent(out) :: status(3)

    type(cell_grid) :: grid
    real(dp), allocatable :: xs(:), ys(:), us(:), vs(:), vols(:), rads(:), r0s(:), hs(:), gn(:), tx(:), ty(:), om(:), cs(:)
    logical, allocatable :: clipped(:)
    real(dp), allocatable :: bx(:), by(:), bxx(:), bxy(:), byy(:), gsx(:), gsy(:), gsc(:)
    ! particles then ghosts (original order): position, velocity, radius, visibility half-plane, parent
    real(dp), allocatable :: xe(:), ye(:), ue(:), ve(:), re(:), ex(:), ey(:), ec(:)
    integer(ip), allocatable :: par(:), slot(:)
    real(dp) :: b, g2, curv, gt, ax, ay, sstar, snew, hn, gain, tc, ct, x0, y0, speed, dtl, tb, sp2, rmax, rcut
    integer(ip) :: i, k, ierr, ibad, kbad, ng, nt
    real(dp), parameter :: omega_min = 0.1_dp
    logical :: inside, variable, fits, covered, sweep

    status = 0
    dt_limit = huge(1.0_dp)
    speed2_max = 0.0_dp
    if (n == 0) return
    rcut = maxval(rad)
    call make_ghosts(rcut)
    call grid_build(nt, xe, ye, maxval(re), per_x0, per_lx, per_y0, per_ly, grid, ierr, re)
    if (ierr /= 0) then
      status(1) = 3
      return
    end if
    call alloc_sorted()
    variable = smoothing_k > 0.0_dp

    sweep = .true.
    if (variable) then
      ! R consistent with the current positions (depth with the radii passed in, R = k sqrt(V/H)),
      ! then depth and Omega with that R, in one pass over the cells
      !$omp parallel do if(nt >= omp_min_n) schedule(static) private(k)
      do i = 1, nt
        k = grid%order(i)
        xs(i) = xe(k); ys(i) = ye(k); vols(i) = vol(par(k)); rads(i) = re(k); r0s(i) = rad0(par(k))
        gsx(i) = ex(k); gsy(i) = ey(k); gsc(i) = ec(k)
      end do
      !$omp end parallel do
      call radius_depth_omega_sorted(nt, xs, ys, vols, rads, r0s, smoothing_k, rad_lo, rad_hi, kernel_id, grid, &
                                     omega_min, n, gsx, gsy, gsc, hs, om, covered)
      rmax = 0.0_dp
      !$omp parallel do if(nt >= omp_min_n) schedule(static) private(k) reduction(max:rmax)
      do i = 1, nt
        k = grid%order(i)
        if (k > n) cycle
        rad(k) = rads(i)
        rmax = max(rmax, rads(i))
      end do
      !$omp end parallel do
      if (nw > 0 .and. rmax > rcut) then
        ! the new radii reach beyond the ghosts: make them for the new largest R (the ghosts of
        ! the first pass were enough for its depth sums, which use R_in), sort again, sweep again
        call make_ghosts(rmax)
        fits = .false.
      else
        re(n + 1:nt) = rad(par(n + 1:nt))
        re(1:n) = rad
        ! the cells must cover the new radii for the forces: keep them (new per-cell reach) or sort
        ! again; depth and Omega are swept again unless every new R was within its cell's block
        call grid_refit(grid, re, rmax, fits)
      end if
      if (.not. fits) then
        call grid_build(nt, xe, ye, rmax, per_x0, per_lx, per_y0, per_ly, grid, ierr, re)
        if (ierr /= 0) then
          status(1) = 3
          return
        end if
        call alloc_sorted()
      end if
      sweep = .not. (fits .and. covered)
    end if

    ! gather into cell order (with the updated R); bed geometry and normal gravity factor at the particles
    ! (ghosts: mirrored position and velocity, the rest from the parent's slot below)
    ibad = huge(1_ip)
    !$omp parallel do if(nt >= omp_min_n) schedule(static) private(k, b, g2, curv, inside) reduction(min:ibad)
    do i = 1, nt
      k = grid%order(i)
      slot(k) = i
      xs(i) = xe(k); ys(i) = ye(k); us(i) = ue(k); vs(i) = ve(k)
      vols(i) = vol(par(k)); rads(i) = re(k)
      gsx(i) = ex(k); gsy(i) = ey(k); gsc(i) = ec(k)
      clipped(i) = radius_clipped(rads(i), rad0(par(k)), rad_lo, rad_hi)
      if (k > n) cycle
      call terrain_sample(nx, ny, dem_x0, dem_y0, dem_dx, dem_dy, z, zx, zy, zxx, zxy, zyy, &
                          xs(i), ys(i), b, bx(i), by(i), bxx(i), bxy(i), byy(i), inside)
      if (.not. inside) ibad = min(ibad, i)
      g2 = bx(i)**2 + by(i)**2
      curv = us(i) * (bxx(i) * us(i) + bxy(i) * vs(i)) + vs(i) * (bxy(i) * us(i) + byy(i) * vs(i))
      gn(i) = max(gravity + curv, 0.0_dp) / (1.0_dp + g2)
    end do
    !$omp end parallel do
    if (ibad < huge(1_ip)) then
      status = [2_ip, grid%order(ibad), 0_ip]
      return
    end if

    if (sweep) call depth_omega_sorted(nt, xs, ys, vols, rads, clipped, variable, kernel_id, grid, omega_min, &
                                       n, gsx, gsy, gsc, hs, om)
    ! a ghost takes its parent's bed data, normal gravity factor, depth and Omega
    !$omp parallel do if(nt >= omp_min_n) schedule(static) private(k)
    do i = 1, nt
      k = grid%order(i)
      if (k <= n) cycle
      k = slot(par(k))
      bx(i) = bx(k); by(i) = by(k); bxx(i) = bxx(k); bxy(i) = bxy(k); byy(i) = byy(k)
      gn(i) = gn(k); hs(i) = hs(k); om(i) = om(k)
    end do
    !$omp end parallel do
    !$omp parallel do if(nt >= omp_min_n) schedule(static)
    do i = 1, nt
      om(i) = gn(i) / om(i)
      cs(i) = sqrt(max(gn(i), 0.0_dp) * hs(i))
    end do
    !$omp end parallel do
    call internal_force_sorted(nt, xs, ys, us, vs, vols, rads, hs, om, cs, kernel_id, av_alpha, av_beta, grid, &
                               n, gsx, gsy, gsc, tx, ty)

    ct = density * gravity
    dtl = huge(1.0_dp)
    sp2 = 0.0_dp
    kbad = huge(1_ip)
    !$omp parallel do if(nt >= omp_min_n) schedule(static) private(k, g2, curv, gt, ax, ay, sstar, snew, hn, gain, tc, x0, y0, &
    !$omp&   speed, tb) reduction(min:dtl, kbad) reduction(max:sp2)
    do i = 1, nt
      k = grid%order(i)
      if (k > n) cycle
      g2 = bx(i)**2 + by(i)**2
      speed = sqrt(us(i)**2 + vs(i)**2 + (bx(i) * us(i) + by(i) * vs(i))**2)
      dtl = min(dtl, 0.5_dp * rads(i) / (cs(i) + speed))
      curv = us(i) * (bxx(i) * us(i) + bxy(i) * vs(i)) + vs(i) * (bxy(i) * us(i) + byy(i) * vs(i))
      ! f = g grad b + t; a = -G^{-1} f - curv grad b/(1+g2) = -f + grad b (grad b.f - curv)/(1+g2)
      ax = gravity * bx(i) + tx(i)
      ay = gravity * by(i) + ty(i)
      gt = (bx(i) * ax + by(i) * ay - curv) / (1.0_dp + g2)
      us(i) = us(i) + dt * (-(ax - gt * bx(i)) + ax_extra(k))
      vs(i) = vs(i) + dt * (-(ay - gt * by(i)) + ay_extra(k))
      ! wall reaction before the friction, so that a column held by a wall can stop
      if (nw > 0) call wall_contact(nw, walls, xs(i), ys(i), dt, us(i), vs(i))
      ! implicit basal friction on the along-bed speed
      sstar = sqrt(us(i)**2 + vs(i)**2 + (bx(i) * us(i) + by(i) * vs(i))**2)
      hn = hs(i) / sqrt(1.0_dp + g2)
      gain = dt / (density * hn)
      tc = density * gn(i) * hs(i) * tan_phi(k)
      call friction_update(sstar, hn, gain, tau_y(k), visc(k), hb_n(k), tc, ct * xi_inv(k), snew, tb)
      if (sstar > 0.0_dp) then
        us(i) = us(i) * (snew / sstar)
        vs(i) = vs(i) * (snew / sstar)
      end if
      tau_b(k) = tb
      depth(k) = hs(i)
      if (variable) then   ! from the step's depth: R_in of the next step
        rad(k) = min(max(smoothing_k * sqrt(vols(i) / hs(i)), rad_lo * rad0(k)), rad_hi * rad0(k))
      end if
      ! drift, walls, periodic wrap
      x0 = xs(i)
      y0 = ys(i)
      xs(i) = xs(i) + dt * us(i)
      ys(i) = ys(i) + dt * vs(i)
      if (nw > 0) call wall_reflect(nw, walls, x0, y0, xs(i), ys(i), us(i), vs(i))
      if (per_lx > 0.0_dp) xs(i) = per_x0 + wrap(xs(i) - per_x0, per_lx)
      if (per_ly > 0.0_dp) ys(i) = per_y0 + wrap(ys(i) - per_y0, per_ly)
      ! scatter back; remember the first (original index) non-finite particle
      x(k) = xs(i); y(k) = ys(i); u(k) = us(i); v(k) = vs(i)
      if (.not. (finite(xs(i)) .and. finite(ys(i)) .and. finite(us(i)) .and. finite(vs(i)) .and. finite(hs(i)))) &
        kbad = min(kbad, k)
      sp2 = max(sp2, us(i)**2 + vs(i)**2)
    end do
    !$omp end parallel do
    dt_limit = dtl
    speed2_max = sp2

    if (kbad < huge(1_ip)) then
      k = kbad
      if (.not. finite(x(k))) then
        status = [1_ip, k, 1_ip]
      else if (.not. finite(y(k))) then
        status = [1_ip, k, 2_ip]
      else if (.not. finite(u(k))) then
        status = [1_ip, k, 3_ip]
      else if (.not. finite(v(k))) then
        status = [1_ip, k, 4_ip]
      else
        status = [1_ip, k, 5_ip]
      end if
    end if
  contains
    !> The particles then their ghosts for a kernel reach (original order, nt = n + ng):
    !> xe, ye, ue, ve, re, the visibility half-plane ex, ey, ec and the parent par.
    !> A ghost is put into the periodic interval with its half-plane.
    subroutine make_ghosts(reach)
      real(dp), intent(in) :: reach
      integer(ip) :: g, kk
      real(dp) :: sh
      if (allocated(xe)) deallocate(xe, ye, ue, ve, re, ex, ey, ec, par, slot)
      ng = 0
      if (nw > 0) then
        allocate(xe(n), ye(n), ue(n), ve(n), ex(n), ey(n), ec(n), par(n))
        call wall_ghosts(n, x, y, u, v, nw, walls, reach, 0_ip, ng, xe(n + 1:), ye(n + 1:), ue(n + 1:), &
                         ve(n + 1:), par(n + 1:), ex(n + 1:), ey(n + 1:), ec(n + 1:))
        deallocate(xe, ye, ue, ve, ex, ey, ec, par)
      end if
      nt = n + ng
      allocate(xe(nt), ye(nt), ue(nt), ve(nt), re(nt), ex(nt), ey(nt), ec(nt), par(nt), slot(nt))
      xe(1:n) = x; ye(1:n) = y; ue(1:n) = u; ve(1:n) = v; re(1:n) = rad
      ex(1:n) = 0.0_dp; ey(1:n) = 0.0_dp; ec(1:n) = -1.0_dp
      par(1:n) = [(kk, kk = 1, n)]
      if (ng == 0) return
      call wall_ghosts(n, x, y, u, v, nw, walls, reach, ng, kk, xe(n + 1:), ye(n + 1:), ue(n + 1:), &
                       ve(n + 1:), par(n + 1:), ex(n + 1:), ey(n + 1:), ec(n + 1:))
      do g = n + 1, nt
        re(g) = rad(par(g))
        if (per_lx > 0.0_dp) then
          sh = per_x0 + modulo(xe(g) - per_x0, per_lx) - xe(g)
          xe(g) = xe(g) + sh
          ec(g) = ec(g) + ex(g) * sh
        end if
        if (per_ly > 0.0_dp) then
          sh = per_y0 + modulo(ye(g) - per_y0, per_ly) - ye(g)
          ye(g) = ye(g) + sh
          ec(g) = ec(g) + ey(g) * sh
        end if
      end do
    end subroutine make_ghosts

    !> The per-slot arrays for nt slots.
    subroutine alloc_sorted()
      if (allocated(xs)) deallocate(xs, ys, us, vs, vols, rads, r0s, hs, gn, tx, ty, bx, by, bxx, bxy, byy, om, cs, &
                                    clipped, gsx, gsy, gsc)
      allocate(xs(nt), ys(nt), us(nt), vs(nt), vols(nt), rads(nt), r0s(nt), hs(nt), gn(nt), tx(nt), ty(nt), &
               bx(nt), by(nt), bxx(nt), bxy(nt), byy(nt), om(nt), cs(nt), clipped(nt), gsx(nt), gsy(nt), gsc(nt))
    end subroutine alloc_sorted

    !> modulo(a, p) (p > 0), without the library call for the particles that did not cross
    !> (0 <= a < p, where modulo returns a exactly).
    pure real(dp) function wrap(a, p)
      real(dp), intent(in) :: a, p
      if (a >= 0.0_dp .and. a < p) then
        wrap = a
      else
        wrap = modulo(a, p)
      end if
    end function wrap

    pure logical function finite(a)
      real(dp), intent(in) :: a
      finite = abs(a) <= huge(a)
    end function finite
  end subroutine advance_step

end module sph2d_step
