!! sph2d_rheology: basal shear stress of a depth-averaged viscoplastic layer.
!! Exact uniform-flow closure (theory.md §2.1, §2.5): for a Herschel-Bulkley
!! fluid tau = tau_y + K gamma^n (Bingham: n = 1, K = mu) on a layer of
!! bed-normal thickness h, a basal stress tau >= tau_y gives the depth-averaged
!! speed
!!   s(tau) = n/(n+1) (tau/K)^(1/n) h (1-z)^(1+1/n) [1 - n(1-z)/(2n+1)],  z = tau_y/tau,
!! which for n = 1 is s = h/(6 mu) (2 tau - 3 tau_y + tau_y^3/tau^2), i.e. the root
!! of 2 tau^3 - 3 (tau_y + 2 mu s/h) tau^2 + tau_y^3 = 0. Inverting s(tau) (monotone)
!! gives tau_b(s, h) without the 3 s/h shortcut.
!! Added stresses: Coulomb tau_c (a constant at given normal stress) and
!! turbulent drag c_t s^2 (Voellmy: c_t = rho g / xi).
!! The friction update is backward Euler on the monotone graph (§2.6):
!!   s_new + dt/(rho h) [tau_v(s_new) + tau_c + c_t s_new^2] = s_star,
!! so a particle can stop within a step but never reverse. Units SI.
module sph2d_rheology
  use sph2d_kinds, only: dp, ip
  implicit none
  private
  public :: yield_speed, hb_basal_stress, friction_update, friction_update_many, friction_lanes

  integer(ip), parameter :: max_iter = 200
  real(dp), parameter :: rel_tol = 1.0e-14_dp
  !! friction_update_many solves this many columns side by side (SIMD lanes and a margin)
  integer(ip), parameter :: friction_lanes = 16

contains

  !! Depth-averaged speed s (m/s) and ds/dtau of a viscoplastic layer under
  !! basal stress tau >= tau_y (zero below yield).
  pure subroutine yield_speed(tau, h, tau_y, kc, n_hb, s, ds)
    real(dp), intent(in) :: tau, h, tau_y, kc, n_hb
    real(dp), intent(out) :: s, ds
    real(dp) :: z, one_minus_z, a, p, dz
    if (tau <= tau_y .or. tau <= 0.0_dp) then
      s = 0.0_dp
      ds = 0.0_dp
      return
    end if
    if (abs(n_hb - 1.0_dp) < 1.0e-12_dp) then
      s = h / (6.0_dp * kc) * (2.0_dp * tau - 3.0_dp * tau_y + tau_y**3 / (tau * tau))
      ds = h / (6.0_dp * kc) * (2.0_dp - 2.0_dp * tau_y**3 / tau**3)
    else
      z = tau_y / tau
      one_minus_z = 1.0_dp - z
      a = n_hb / (n_hb + 1.0_dp) * (tau / kc)**(1.0_dp / n_hb) * h
      p = 1.0_dp - n_hb * one_minus_z / (2.0_dp * n_hb + 1.0_dp)
      s = a * one_minus_z**(1.0_dp + 1.0_dp / n_hb) * p
      ! d/dtau: a' = a/(n tau); dz/dtau = -z/tau
      dz = -z / tau
      ds = a / (n_hb * tau) * one_minus_z**(1.0_dp + 1.0_dp / n_hb) * p &
         + a * (1.0_dp + 1.0_dp / n_hb) * one_minus_z**(1.0_dp / n_hb) * (-dz) * p &
         + a * one_minus_z**(1.0_dp + 1.0_dp / n_hb) * (n_hb / (2.0_dp * n_hb + 1.0_dp)) * dz
    end if
  end subroutine yield_speed

  !! Exact basal stress tau_b (Pa) of a layer moving at depth-averaged speed s:
  !! the inverse of yield_speed, by safeguarded Newton (bracketed bisection).
  pure function hb_basal_stress(s, h, tau_y, kc, n_hb) result(tau)
    real(dp), intent(in) :: s, h, tau_y, kc, n_hb
    real(dp) :: tau
    tau = solve_stress(s, h, tau_y, kc, n_hb, 0.0_dp, 0.0_dp, 0.0_dp)
  end function hb_basal_stress

  !! Backward-Euler friction update of the along-bed speed (see module banner).
  !! gain = dt/(rho h). On exit s_new in [0, s_star] and tau_b the basal stress
  !! (at rest: the stress that holds the layer, at most tau_y + tau_c).
  pure subroutine friction_update(s_star, h, gain, tau_y, kc, n_hb, tau_c, c_t, s_new, tau_b)
    real(dp), intent(in) :: s_star, h, gain, tau_y, kc, n_hb, tau_c, c_t
    real(dp), intent(out) :: s_new, tau_b
    real(dp) :: q, a, tv, ds
    if (gain * (max(tau_y, 0.0_dp) + tau_c) >= s_star) then
      s_new = 0.0_dp
      ! at rest in a zero step (gain = 0, the depth-only step of pysph2d.solver.prepare): 0, not 0/0
      if (s_star /= 0.0_dp) then
        tau_b = s_star / gain
      else
        tau_b = 0.0_dp
      end if
      return
    end if
    if (kc <= 0.0_dp) then
      ! no viscosity: a plug moving at any speed on its yield stress (the limit kc -> 0 of the law),
      ! s + gain (tau_y + tau_c + c_t s^2) = s_star, solved stably (tau_y = 0: plain Coulomb/Voellmy)
      q = s_star - gain * (max(tau_y, 0.0_dp) + tau_c)
      a = gain * c_t
      s_new = 2.0_dp * q / (1.0_dp + sqrt(1.0_dp + 4.0_dp * a * q))
      tau_b = max(tau_y, 0.0_dp) + tau_c + c_t * s_new * s_new
      return
    end if
    tv = solve_stress(s_star, h, tau_y, kc, n_hb, gain, tau_c, c_t)
    call yield_speed(tv, h, tau_y, kc, n_hb, s_new, ds)
    s_new = min(max(s_new, 0.0_dp), s_star)
    tau_b = tv + tau_c + c_t * s_new * s_new
  end subroutine friction_update

  !! friction_update for m columns (m <= friction_lanes) at once, each column's result a function of
  !! its own inputs only (so the same whatever the other columns are). The moving Bingham columns
  !! (n = 1, kc > 0; the common case) are solved side by side in one branch-free loop that the
  !! compiler vectorises, by Newton on d = tau - tau_y from an upper bracket. For n = 1,
  !!   s = h/(6 kc) (2 tau - 3 tau_y + tau_y^3/tau^2) = h/(6 kc) d^2 (2 tau + tau_y)/tau^2
  !! (the second form has no cancellation near yield, where the first loses every digit of s)
  !! and the residual F(d) = s + gain (d + c_t s^2) - r0, r0 = s_star - gain (tau_y + tau_c) > 0, is
  !! convex and increasing for d >= 0 (s'' >= 0, s^2 convex as s >= 0 rises); F >= 0 at the
  !! bracket, so Newton falls monotonically onto the root without a bisection safeguard. The
  !! bracket is the least of solve_stress's (s >= h/(3 kc) (tau - 3/2 tau_y); tau <= s_star/gain)
  !! and the root of s >= h/(3 kc) d^2/tau (tight near yield). A column stops iterating (frozen)
  !! once its step is below rel_tol tau, as in solve_stress.
  !! The other columns (at rest, Herschel-Bulkley, plain Coulomb/Voellmy) go to friction_update.
  pure subroutine friction_update_many(m, s_star, h, gain, tau_y, kc, n_hb, tau_c, c_t, s_new, tau_b)
    integer(ip), intent(in) :: m
    real(dp), intent(in) :: s_star(m), h(m), gain(m), tau_y(m), kc(m), n_hb(m), tau_c(m), c_t(m)
    real(dp), intent(out) :: s_new(m), tau_b(m)
    integer(ip), parameter :: nl = friction_lanes
    real(dp), dimension(nl) :: d, dhi, ty, hk, r0, g, ct, ss, hh, kk, nn, tc, fb
    logical :: bing(nl)
    real(dp) :: run(nl), nrun, a, t0, b, tau, s
    integer(ip) :: l, it
    ! the lanes: the m columns, then idle lanes (not Bingham: kc = 0)
    do l = 1, m
      ss(l) = s_star(l); hh(l) = h(l); g(l) = gain(l); ty(l) = max(tau_y(l), 0.0_dp); kk(l) = kc(l)
      nn(l) = n_hb(l); tc(l) = tau_c(l); ct(l) = c_t(l)
    end do
    do l = m + 1, nl
      ss(l) = 0.0_dp; hh(l) = 1.0_dp; g(l) = 1.0_dp; ty(l) = 0.0_dp; kk(l) = 0.0_dp
      nn(l) = 1.0_dp; tc(l) = 0.0_dp; ct(l) = 0.0_dp
    end do
    ! branch-free set-up of every lane (values of lanes that are not Bingham replaced by harmless ones)
    do l = 1, nl
      ! (a product of 0/1 flags, not .and.: the form that vectorises)
      fb(l) = merge(1.0_dp, 0.0_dp, abs(nn(l) - 1.0_dp) < 1.0e-12_dp) * merge(1.0_dp, 0.0_dp, kk(l) > 0.0_dp) &
              * merge(1.0_dp, 0.0_dp, hh(l) > 0.0_dp) * merge(1.0_dp, 0.0_dp, g(l) > 0.0_dp) &
              * merge(1.0_dp, 0.0_dp, g(l) <= huge(1.0_dp)) * merge(1.0_dp, 0.0_dp, ss(l) <= huge(1.0_dp)) &
              * merge(1.0_dp, 0.0_dp, g(l) * (ty(l) + tc(l)) < ss(l))
      bing(l) = fb(l) > 0.0_dp
      ! the divisors of a lane that is not Bingham made harmless (its values are replaced below, never
      ! used): with its own (kc = 0: h/(6 kc) = inf, then inf * 0; gain = 0 in a zero step: 0/0) the
      ! set-up raised divide-by-zero and invalid on every step, which hid any other in a run with the
      ! traps on (docs/fortran_checks.md); only divisions change, so a Bingham lane's arithmetic is the same
      hk(l) = merge(hh(l), 1.0_dp, bing(l)) / (6.0_dp * merge(kk(l), 1.0_dp, bing(l)))
      r0(l) = ss(l) - g(l) * (ty(l) + tc(l))
      a = 2.0_dp * hk(l)                         ! h/(3 kc)
      t0 = 1.5_dp * ty(l) + ss(l) / a + tiny(1.0_dp)
      t0 = min(t0, max(ss(l) / merge(g(l), 1.0_dp, bing(l)), ty(l)))
      t0 = min(t0, (ss(l) + 1.5_dp * a * ty(l) - g(l) * tc(l)) / (a + g(l)))
      ! (a + g) d^2 + (g ty - r0) d - r0 ty = 0: where h/(3 kc) d^2/tau + g d = r0
      b = r0(l) - g(l) * ty(l)
      ! (max: a lane held at rest, not Bingham, has r0 < 0 and may have a negative discriminant)
      d(l) = max(min(t0 - ty(l), (b + sqrt(max(b * b + 4.0_dp * (a + g(l)) * r0(l) * ty(l), 0.0_dp))) &
                                 / (2.0_dp * (a + g(l)))), 0.0_dp)
      ! a lane that is not Bingham: d = 1 over ty = 1 with r0 = 0 (converges at once, not used)
      ty(l) = merge(ty(l), 1.0_dp, bing(l))
      hk(l) = merge(hk(l), 1.0_dp, bing(l))
      r0(l) = merge(r0(l), 0.0_dp, bing(l))
      g(l) = merge(g(l), 1.0_dp, bing(l))
      ct(l) = merge(ct(l), 0.0_dp, bing(l))
      d(l) = merge(d(l), 1.0_dp, bing(l))
      dhi(l) = d(l)
    end do
    run = fb
    do it = 1, max_iter
      call newton_lanes(nl, ty, hk, g, ct, r0, dhi, d, run, nrun)
      if (nrun == 0.0_dp) exit
    end do
    do l = 1, m
      if (bing(l)) then
        tau = ty(l) + d(l)
        s = hk(l) * d(l) * d(l) * (2.0_dp * tau + ty(l)) / (tau * tau)
        s_new(l) = min(max(s, 0.0_dp), s_star(l))
        tau_b(l) = tau + tau_c(l) + c_t(l) * s_new(l) * s_new(l)
      else
        call friction_update(s_star(l), h(l), gain(l), tau_y(l), kc(l), n_hb(l), tau_c(l), c_t(l), s_new(l), tau_b(l))
      end if
    end do
  end subroutine friction_update_many

  !! One Newton step of friction_update_many on its nl lanes (d = tau - tau_y; run(l) = 1 while
  !! lane l iterates, 0 once converged: then d(l) is left as it is); nrun: how many still run.
  !! Flags as reals and explicit-shape arrays: the form gfortran vectorises.
  pure subroutine newton_lanes(nl, ty, hk, g, ct, r0, dhi, d, run, nrun)
    integer(ip), intent(in) :: nl
    real(dp), intent(in) :: ty(nl), hk(nl), g(nl), ct(nl), r0(nl), dhi(nl)
    real(dp), intent(inout) :: d(nl), run(nl)
    real(dp), intent(out) :: nrun
    real(dp) :: tau, inv, s, ds, f, df, step, dn
    integer(ip) :: l
    nrun = 0.0_dp
    do l = 1, nl
      tau = ty(l) + d(l)
      inv = 1.0_dp / tau
      s = hk(l) * d(l) * d(l) * (2.0_dp * tau + ty(l)) * inv * inv
      ds = 2.0_dp * hk(l) * d(l) * (tau * tau + tau * ty(l) + ty(l) * ty(l)) * inv * inv * inv
      f = s + g(l) * (d(l) + ct(l) * s * s) - r0(l)
      df = ds * (1.0_dp + 2.0_dp * g(l) * ct(l) * s) + g(l)
      step = f / df
      dn = min(max(d(l) - step, 0.0_dp), dhi(l))
      d(l) = merge(dn, d(l), run(l) > 0.0_dp)
      run(l) = merge(run(l), 0.0_dp, abs(step) > rel_tol * tau)
      nrun = nrun + run(l)
    end do
  end subroutine newton_lanes

  !! Root tau >= tau_y of the increasing function
  !!   F(tau) = s(tau) + gain (tau + tau_c + c_t s(tau)^2) - s_star;
  !! gain = 0 inverts s(tau) = s_star alone.
  pure function solve_stress(s_star, h, tau_y, kc, n_hb, gain, tau_c, c_t) result(tau)
    real(dp), intent(in) :: s_star, h, tau_y, kc, n_hb, gain, tau_c, c_t
    real(dp) :: tau, lo, hi, f, df, s, ds, step, ty, t0
    integer(ip) :: it
    ty = max(tau_y, 0.0_dp)
    if (s_star <= 0.0_dp .or. kc <= 0.0_dp) then   ! at rest, or no viscosity: a plug on its yield stress
      tau = ty
      return
    end if
    lo = ty
    ! upper bracket: s(tau) >= s_star there (Bingham bound 3/2 tau_y + 3 kc s/h, then doubled)
    hi = 1.5_dp * ty + 3.0_dp * kc * s_star / h + tiny(1.0_dp)
    do it = 1, max_iter
      f = residual(hi)
      if (f >= 0.0_dp) exit
      lo = hi
      hi = 2.0_dp * hi
    end do
    if (gain > 0.0_dp) hi = min(hi, max(s_star / gain, lo))
    if (abs(n_hb - 1.0_dp) < 1.0e-12_dp .and. kc > 0.0_dp .and. h > 0.0_dp) then
      ! Bingham: s(tau) >= h/(3k) (tau - 3/2 tau_y), so the root t0 of that line plus the
      ! gain term has F(t0) >= 0: a tighter upper bracket, close to the root once tau >> tau_y
      t0 = (s_star + 1.5_dp * (h / (3.0_dp * kc)) * ty - gain * tau_c) / (h / (3.0_dp * kc) + gain)
      if (t0 > lo .and. t0 < hi) hi = t0
    end if
    tau = hi
    do it = 1, max_iter
      call yield_speed(tau, h, ty, kc, n_hb, s, ds)
      f = s + gain * (tau + tau_c + c_t * s * s) - s_star     ! residual(tau), reusing s
      if (f > 0.0_dp) then
        hi = tau
      else
        lo = tau
      end if
      df = ds * (1.0_dp + 2.0_dp * gain * c_t * s) + gain
      if (df > 0.0_dp) then
        step = f / df
        ! converged: test before the bracket safeguard, which would otherwise take a
        ! round-off-sized Newton step that lands on the bracket end for a bisection
        ! restart (measured: 30 extra iterations near the root)
        if (abs(step) <= rel_tol * tau) then
          tau = min(max(tau - step, lo), hi)
          exit
        end if
        tau = tau - step
      else
        step = hi - lo
        tau = lo - 1.0_dp
      end if
      if (tau <= lo .or. tau >= hi) then
        tau = 0.5_dp * (lo + hi)
        step = hi - lo
      end if
      if (abs(step) <= rel_tol * tau .or. hi - lo <= rel_tol * hi) exit
    end do
  contains
    pure real(dp) function residual(t)
      real(dp), intent(in) :: t
      real(dp) :: ss, dss
      call yield_speed(t, h, ty, kc, n_hb, ss, dss)
      residual = ss + gain * (t + tau_c + c_t * ss * ss) - s_star
    end function residual
  end function solve_stress

end module sph2d_rheology
