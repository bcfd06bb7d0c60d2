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
!! largest kernel radius, appended after the n particles (ghost p > n has parent
!! par_of(p)) and sorted into the same cell list; they carry the parent's volume,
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
!! 3 periodic length shorter than twice the kernel radius; 4 (from sph2d_api sph_step) a packed
!! array whose width is not sph2d_layout's (status(2): 1 q, 2 aux, 3 par, 4 dem, 5 dem_head).
!! speed2_max: the largest u^2 + v^2 after the step (for the caller's speed bound).
!!
!! Speed: one cell-list build (two if a variable R outgrows its cells), one
!! sweep for depth and Omega (with a variable R, in the same pass: the depth with
!! R_in and the new R, the second sum over the pairs kept from the first), one for
!! the forces, and one loop for kick, friction, drift, scatter and the finite
!! check, in chunks of friction_lanes slots whose frictions are solved side by
!! side (sph2d_rheology friction_update_many); every loop is an OpenMP loop whose per-particle sums do not
!! depend on the thread count.
module sph2d_step
  use sph2d_kinds, only: dp, ip, omp_min_n, omega_min
  use sph2d_layout, only: nq, iq_x, iq_y, iq_u, iq_v, iq_radius, naux, ia_volume, ia_radius0, ia_tau_y, &
                          ia_consistency, ia_hb_n, ia_tan_phi, ia_xi_inv, ia_ax_extra, ia_ay_extra, &
                          npar, ipar_gravity, ipar_density, ipar_dt, ipar_av_alpha, ipar_av_beta, &
                          ipar_smoothing_k, ipar_rad_lo, ipar_rad_hi, ipar_per_x0, ipar_per_lx, ipar_per_y0, &
                          ipar_per_ly, ipar_bend, ndem, nhead
  use sph2d_neighbours, only: cell_grid, grid_build, grid_refit
  use sph2d_terrain, only: dem_grid, dem_bind, terrain_sample, terrain_slope
  use sph2d_depth, only: depth_omega_sorted, radius_depth_omega_sorted, radius_clipped
  use sph2d_momentum, only: internal_force_sorted
  use sph2d_rheology, only: friction_update_many, friction_lanes
  use sph2d_walls, only: wall_contact, wall_reflect
  use sph2d_ghosts, only: wall_ghosts
  implicit none
  private
  public :: advance_step

  !! ghosts are made for this times the largest radius passed in (see advance_step)
  real(dp), parameter :: ghost_margin = 1.1_dp

contains

  !> The velocity (u, v) of a column that was tangent to the bed of slope (bx0, by0) turned onto the
  !> tangent plane of the bed at its new position (x, y), its along-bed speed kept: the bed's normal
  !> reaction turns a column without work, however sharp the bend it crossed in the step (theory.md
  !> section 1.4 (d)). Off the DEM the clamped samples are used (the next step stops or removes the column).
  pure subroutine turn_onto_bed(bed, x, y, bx0, by0, u, v)
    type(dem_grid), intent(in) :: bed
    real(dp), intent(in) :: x, y, bx0, by0
    real(dp), intent(inout) :: u, v
    real(dp) :: bx1, by1, d, w, g1, ut, vt, wt, s0, st
    call terrain_slope(bed, x, y, bx1, by1)
    d = (bx0 - bx1) * u + (by0 - by1) * v    ! the velocity's component along the new normal (-bx1, -by1, 1)
    if (d == 0.0_dp) return
    w = bx0 * u + by0 * v
    g1 = 1.0_dp + bx1**2 + by1**2
    ut = u + d * bx1 / g1
    vt = v + d * by1 / g1
    wt = w - d / g1
    s0 = sqrt(u**2 + v**2 + w**2)
    st = sqrt(ut**2 + vt**2 + wt**2)
    if (st > 0.0_dp) then
      u = ut * (s0 / st)
      v = vt * (s0 / st)
    end if
  end subroutine turn_onto_bed

  !> One step. q(n, nq) the state (updated), aux(n, naux) the per-particle inputs, par(npar) the
  !> numerics, dem(nx*ny, ndem) and dem_head(nhead) the DEM: columns and entries as sph2d_layout
  !> names them. walls(4 nw): x1, y1, x2, y2 of each segment.
  subroutine advance_step(n, q, aux, par, nx, ny, dem_head, dem, nw, walls, kernel_id, &
                          depth, tau_b, dt_limit, speed2_max, status)
    integer(ip), intent(in) :: n, nx, ny, nw, kernel_id
    real(dp), intent(inout) :: q(n, nq)
    real(dp), intent(in) :: aux(n, naux), par(npar), dem_head(nhead)
    real(dp), intent(in), target :: dem(nx * ny, ndem)
    real(dp), intent(in) :: walls(4 * nw)
    real(dp), intent(out) :: depth(n), tau_b(n), dt_limit, speed2_max
    integer(ip), intent(out) :: status(3)

    type(dem_grid) :: bed
    type(cell_grid) :: grid
    ! per slot (cell order): position, velocity, volume, radius, initial radius, depth H, normal gravity
    ! factor N, internal force, Omega, N/Omega, sound speed
    real(dp), allocatable :: xs(:), ys(:), us(:), vs(:), vols(:), rads(:), r0s(:), hv(:), gn(:), tx(:), ty(:), &
                             omega(:), n_over_omega(:), cs(:)
    logical, allocatable :: clipped(:)
    real(dp), allocatable :: bx(:), by(:), bxx(:), bxy(:), byy(:), gsx(:), gsy(:), gsc(:)
    ! particles then ghosts (original order): position, velocity, radius, visibility half-plane, parent
    real(dp), allocatable :: xe(:), ye(:), ue(:), ve(:), re(:), ex(:), ey(:), ec(:)
    integer(ip), allocatable :: par_of(:), slot(:)
    real(dp) :: b, g2, curv, gt, ax, ay, ct, x0, y0, speed, dtl, sp2, rmax, rcut, bend
    ! one chunk of columns for the friction: along-bed speed, thickness, gain, material, result
    real(dp), dimension(friction_lanes) :: fs, fh, fg, fty, fkc, fn, ftc, fct, fsn, ftb
    real(dp) :: gravity, density, dt, av_alpha, av_beta, smoothing_k, rad_lo, rad_hi, per_x0, per_lx, per_y0, per_ly
    integer(ip) :: i, p, ierr, ibad, pbad, ng, nt, c0, nl, l
    logical :: inside, variable, fits, covered, sweep

    status = 0
    dt_limit = huge(1.0_dp)
    speed2_max = 0.0_dp
    if (n == 0) return
    gravity = par(ipar_gravity)
    density = par(ipar_density)
    dt = par(ipar_dt)
    av_alpha = par(ipar_av_alpha)
    av_beta = par(ipar_av_beta)
    smoothing_k = par(ipar_smoothing_k)
    rad_lo = par(ipar_rad_lo)
    rad_hi = par(ipar_rad_hi)
    per_x0 = par(ipar_per_x0)
    per_lx = par(ipar_per_lx)
    per_y0 = par(ipar_per_y0)
    per_ly = par(ipar_per_ly)
    bend = par(ipar_bend)
    call dem_bind(nx, ny, dem_head, dem, bed)

    ! ghosts for a reach a little beyond the largest R passed in: a variable R that grows within
    ! the step by less than the margin (a spreading flow: every step) needs no second set of
    ! ghosts, cell list and depth sweep; the extra ghosts lie beyond every kernel, adding no term
    rcut = ghost_margin * maxval(q(:, iq_radius))
    call make_ghosts(rcut)
    ! on an open grid the cells too are sized for the margin (when the largest R sets them), so that
    ! a grown R still fits them (grid_refit) without a second cell list and depth sweep; a periodic
    ! grid's cells are R wide, and wider cells would only add candidates
    if (per_lx > 0.0_dp .or. per_ly > 0.0_dp) then
      call grid_build(nt, xe, ye, maxval(re), per_x0, per_lx, per_y0, per_ly, grid, ierr, re)
    else
      call grid_build(nt, xe, ye, max(rcut, maxval(re)), per_x0, per_lx, per_y0, per_ly, grid, ierr, re)
    end if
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
      !$omp parallel do if(nt >= omp_min_n) schedule(static) private(p)
      do i = 1, nt
        p = grid%order(i)
        xs(i) = xe(p); ys(i) = ye(p); vols(i) = aux(par_of(p), ia_volume); rads(i) = re(p)
        r0s(i) = aux(par_of(p), ia_radius0)
        gsx(i) = ex(p); gsy(i) = ey(p); gsc(i) = ec(p)
      end do
      !$omp end parallel do
      call radius_depth_omega_sorted(nt, xs, ys, vols, rads, r0s, smoothing_k, rad_lo, rad_hi, kernel_id, grid, &
                                     omega_min, n, gsx, gsy, gsc, hv, omega, covered)
      rmax = 0.0_dp
      !$omp parallel do if(nt >= omp_min_n) schedule(static) private(p) reduction(max:rmax)
      do i = 1, nt
        p = grid%order(i)
        if (p > n) cycle
        q(p, iq_radius) = rads(i)
        rmax = max(rmax, rads(i))
      end do
      !$omp end parallel do
      if (nw > 0 .and. rmax > rcut) then
        ! the new radii reach beyond the ghosts: make them for the new largest R (the ghosts of
        ! the first pass were enough for its depth sums, which use R_in), sort again, sweep again
        call make_ghosts(rmax)
        fits = .false.
      else
        re(n + 1:nt) = q(par_of(n + 1:nt), iq_radius)
        re(1:n) = q(:, iq_radius)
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
    !$omp parallel do if(nt >= omp_min_n) schedule(static) private(p, b, g2, curv, inside) reduction(min:ibad)
    do i = 1, nt
      p = grid%order(i)
      slot(p) = i
      xs(i) = xe(p); ys(i) = ye(p); us(i) = ue(p); vs(i) = ve(p)
      vols(i) = aux(par_of(p), ia_volume); rads(i) = re(p)
      gsx(i) = ex(p); gsy(i) = ey(p); gsc(i) = ec(p)
      clipped(i) = radius_clipped(rads(i), aux(par_of(p), ia_radius0), rad_lo, rad_hi)
      if (p > n) cycle
      call terrain_sample(bed, xs(i), ys(i), b, bx(i), by(i), bxx(i), bxy(i), byy(i), inside)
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
                                       n, gsx, gsy, gsc, hv, omega)
    ! a ghost takes its parent's bed data, normal gravity factor, depth and Omega
    !$omp parallel do if(nt >= omp_min_n) schedule(static) private(p)
    do i = 1, nt
      p = grid%order(i)
      if (p <= n) cycle
      p = slot(par_of(p))
      bx(i) = bx(p); by(i) = by(p); bxx(i) = bxx(p); bxy(i) = bxy(p); byy(i) = byy(p)
      gn(i) = gn(p); hv(i) = hv(p); omega(i) = omega(p)
    end do
    !$omp end parallel do
    !$omp parallel do if(nt >= omp_min_n) schedule(static)
    do i = 1, nt
      n_over_omega(i) = gn(i) / omega(i)
      cs(i) = sqrt(max(gn(i), 0.0_dp) * hv(i))
    end do
    !$omp end parallel do
    call internal_force_sorted(nt, xs, ys, us, vs, vols, rads, hv, n_over_omega, cs, kernel_id, av_alpha, av_beta, &
                               grid, n, gsx, gsy, gsc, tx, ty)

    ct = density * gravity
    dtl = huge(1.0_dp)
    sp2 = 0.0_dp
    pbad = huge(1_ip)
    ! in chunks of friction_lanes slots: kick, then the friction of the chunk's columns side by
    ! side (friction_update_many), then drift and scatter
    !$omp parallel do if(nt >= omp_min_n) schedule(static) private(c0, nl, l, i, p, g2, curv, gt, ax, ay, x0, y0, &
    !$omp&   speed, fs, fh, fg, fty, fkc, fn, ftc, fct, fsn, ftb) reduction(min:dtl, pbad) reduction(max:sp2)
    do c0 = 1, nt, friction_lanes
      nl = min(friction_lanes, nt - c0 + 1)
      do l = 1, nl
        i = c0 + l - 1
        p = grid%order(i)
        if (p > n) then              ! a ghost: a column at rest, not used
          fs(l) = 0.0_dp; fh(l) = 1.0_dp; fg(l) = 1.0_dp; fty(l) = 0.0_dp; fkc(l) = 0.0_dp; fn(l) = 1.0_dp
          ftc(l) = 0.0_dp; fct(l) = 0.0_dp
          cycle
        end if
        g2 = bx(i)**2 + by(i)**2
        speed = sqrt(us(i)**2 + vs(i)**2 + (bx(i) * us(i) + by(i) * vs(i))**2)
        dtl = min(dtl, 0.5_dp * rads(i) / (cs(i) + speed))
        curv = us(i) * (bxx(i) * us(i) + bxy(i) * vs(i)) + vs(i) * (bxy(i) * us(i) + byy(i) * vs(i))
        ! f = g grad b + t; a = -G^{-1} f - curv grad b/(1+g2) = -f + grad b (grad b.f - curv)/(1+g2)
        ax = gravity * bx(i) + tx(i)
        ay = gravity * by(i) + ty(i)
        gt = (bx(i) * ax + by(i) * ay - (1.0_dp - bend) * curv) / (1.0_dp + g2)
        us(i) = us(i) + dt * (-(ax - gt * bx(i)) + aux(p, ia_ax_extra))
        vs(i) = vs(i) + dt * (-(ay - gt * by(i)) + aux(p, ia_ay_extra))
        ! wall reaction before the friction, so that a column held by a wall can stop
        if (nw > 0) call wall_contact(nw, walls, xs(i), ys(i), dt, us(i), vs(i))
        ! implicit basal friction on the along-bed speed
        fs(l) = sqrt(us(i)**2 + vs(i)**2 + (bx(i) * us(i) + by(i) * vs(i))**2)
        fh(l) = hv(i) / sqrt(1.0_dp + g2)
        fg(l) = dt / (density * fh(l))
        ftc(l) = density * gn(i) * hv(i) * aux(p, ia_tan_phi)
        fty(l) = aux(p, ia_tau_y)
        fkc(l) = aux(p, ia_consistency)
        fn(l) = aux(p, ia_hb_n)
        fct(l) = ct * aux(p, ia_xi_inv)
      end do
      call friction_update_many(nl, fs, fh, fg, fty, fkc, fn, ftc, fct, fsn, ftb)
      do l = 1, nl
        i = c0 + l - 1
        p = grid%order(i)
        if (p > n) cycle
        if (fs(l) > 0.0_dp) then
          us(i) = us(i) * (fsn(l) / fs(l))
          vs(i) = vs(i) * (fsn(l) / fs(l))
        end if
        tau_b(p) = ftb(l)
        depth(p) = hv(i)
        if (variable) then   ! from the step's depth: R_in of the next step
          q(p, iq_radius) = min(max(smoothing_k * sqrt(vols(i) / hv(i)), rad_lo * aux(p, ia_radius0)), &
                                rad_hi * aux(p, ia_radius0))
        end if
        ! drift, walls, periodic wrap
        x0 = xs(i)
        y0 = ys(i)
        xs(i) = xs(i) + dt * us(i)
        ys(i) = ys(i) + dt * vs(i)
        if (nw > 0) call wall_reflect(nw, walls, x0, y0, xs(i), ys(i), us(i), vs(i))
        if (per_lx > 0.0_dp) xs(i) = per_x0 + wrap(xs(i) - per_x0, per_lx)
        if (per_ly > 0.0_dp) ys(i) = per_y0 + wrap(ys(i) - per_y0, per_ly)
        if (bend > 0.0_dp) call turn_onto_bed(bed, xs(i), ys(i), bx(i), by(i), us(i), vs(i))
        ! scatter back; remember the first (original index) non-finite particle
        q(p, iq_x) = xs(i); q(p, iq_y) = ys(i); q(p, iq_u) = us(i); q(p, iq_v) = vs(i)
        if (.not. (finite(xs(i)) .and. finite(ys(i)) .and. finite(us(i)) .and. finite(vs(i)) .and. finite(hv(i)))) &
          pbad = min(pbad, p)
        sp2 = max(sp2, us(i)**2 + vs(i)**2)
      end do
    end do
    !$omp end parallel do
    dt_limit = dtl
    speed2_max = sp2

    if (pbad < huge(1_ip)) then
      p = pbad
      if (.not. finite(q(p, iq_x))) then
        status = [1_ip, p, 1_ip]
      else if (.not. finite(q(p, iq_y))) then
        status = [1_ip, p, 2_ip]
      else if (.not. finite(q(p, iq_u))) then
        status = [1_ip, p, 3_ip]
      else if (.not. finite(q(p, iq_v))) then
        status = [1_ip, p, 4_ip]
      else
        status = [1_ip, p, 5_ip]
      end if
    end if
  contains
    !> The particles then their ghosts for a kernel reach (original order, nt = n + ng):
    !> xe, ye, ue, ve, re, the visibility half-plane ex, ey, ec and the parent par_of.
    !> A ghost is put into the periodic interval with its half-plane.
    subroutine make_ghosts(reach)
      real(dp), intent(in) :: reach
      integer(ip) :: g, pp
      real(dp) :: sh
      if (allocated(xe)) deallocate(xe, ye, ue, ve, re, ex, ey, ec, par_of, slot)
      ng = 0
      if (nw > 0) then
        allocate(xe(n), ye(n), ue(n), ve(n), ex(n), ey(n), ec(n), par_of(n))
        call wall_ghosts(n, q(:, iq_x), q(:, iq_y), q(:, iq_u), q(:, iq_v), nw, walls, reach, 0_ip, ng, &
                         xe(n + 1:), ye(n + 1:), ue(n + 1:), ve(n + 1:), par_of(n + 1:), ex(n + 1:), ey(n + 1:), &
                         ec(n + 1:))
        deallocate(xe, ye, ue, ve, ex, ey, ec, par_of)
      end if
      nt = n + ng
      allocate(xe(nt), ye(nt), ue(nt), ve(nt), re(nt), ex(nt), ey(nt), ec(nt), par_of(nt), slot(nt))
      xe(1:n) = q(:, iq_x); ye(1:n) = q(:, iq_y); ue(1:n) = q(:, iq_u); ve(1:n) = q(:, iq_v)
      re(1:n) = q(:, iq_radius)
      ex(1:n) = 0.0_dp; ey(1:n) = 0.0_dp; ec(1:n) = -1.0_dp
      par_of(1:n) = [(pp, pp = 1, n)]
      if (ng == 0) return
      call wall_ghosts(n, q(:, iq_x), q(:, iq_y), q(:, iq_u), q(:, iq_v), nw, walls, reach, ng, pp, &
                       xe(n + 1:), ye(n + 1:), ue(n + 1:), ve(n + 1:), par_of(n + 1:), ex(n + 1:), ey(n + 1:), &
                       ec(n + 1:))
      do g = n + 1, nt
        re(g) = q(par_of(g), iq_radius)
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
      if (allocated(xs)) deallocate(xs, ys, us, vs, vols, rads, r0s, hv, gn, tx, ty, bx, by, bxx, bxy, byy, omega, &
                                    n_over_omega, cs, clipped, gsx, gsy, gsc)
      allocate(xs(nt), ys(nt), us(nt), vs(nt), vols(nt), rads(nt), r0s(nt), hv(nt), gn(nt), tx(nt), ty(nt), &
               bx(nt), by(nt), bxx(nt), bxy(nt), byy(nt), omega(nt), n_over_omega(nt), cs(nt), clipped(nt), &
               gsx(nt), gsy(nt), gsc(nt))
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
