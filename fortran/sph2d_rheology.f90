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
  public :: yield_speed, hb_basal_stress, friction_update

  integer(ip), parameter :: max_iter = 200
  real(dp), parameter :: rel_tol = 1.0e-14_dp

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
      tau_b = s_star / gain
      return
    end if
    if (kc <= 0.0_dp) then
      ! no viscoplastic law: s + gain (tau_c + c_t s^2) = s_star, solved stably
      q = s_star - gain * tau_c
      a = gain * c_t
      s_new = 2.0_dp * q / (1.0_dp + sqrt(1.0_dp + 4.0_dp * a * q))
      tau_b = tau_c + c_t * s_new * s_new
      return
    end if
    tv = solve_stress(s_star, h, tau_y, kc, n_hb, gain, tau_c, c_t)
    call yield_speed(tv, h, tau_y, kc, n_hb, s_new, ds)
    s_new = min(max(s_new, 0.0_dp), s_star)
    tau_b = tv + tau_c + c_t * s_new * s_new
  end subroutine friction_update

  !! Root tau >= tau_y of the increasing function
  !!   F(tau) = s(tau) + gain (tau + tau_c + c_t s(tau)^2) - s_star;
  !! gain = 0 inverts s(tau) = s_star alone.
  pure function solve_stress(s_star, h, tau_y, kc, n_hb, gain, tau_c, c_t) result(tau)
    real(dp), intent(in) :: s_star, h, tau_y, kc, n_hb, gain, tau_c, c_t
    real(dp) :: tau, lo, hi, f, df, s, ds, step, ty, t0
    integer(ip) :: it
    ty = max(tau_y, 0.0_dp)
    if (s_star <= 0.0_dp) then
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
