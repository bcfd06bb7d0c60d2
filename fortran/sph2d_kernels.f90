!! sph2d_kernels: 2D SPH kernels with compact support radius R (Pastor's h').
!!   kernel_id 1: cubic spline (M4), W = 40/(7 pi R^2) {1-6q^2+6q^3 (q<1/2); 2(1-q)^3 (q<1)}
!!   kernel_id 2: Wendland C2,      W = 7/(pi R^2) (1-q)^4 (1+4q)
!! with q = r/R. Both integrate to one over the disc of radius R.
!! Units: r and R in m, W in 1/m^2, dW/dr in 1/m^3.
module sph2d_kernels
  use sph2d_kinds, only: dp, ip, pi
  implicit none
  private
  public :: kernel_w, kernel_dwdr, kernel_shape, kernel_shape_clamped, kernel_norm, kernel_cubic, kernel_wendland

  integer(ip), parameter :: kernel_cubic = 1_ip
  integer(ip), parameter :: kernel_wendland = 2_ip

contains

  !! Kernel value W(r, R).
  pure elemental function kernel_w(kernel_id, r, radius) result(w)
    integer(ip), intent(in) :: kernel_id
    real(dp), intent(in) :: r, radius
    real(dp) :: w, q, sigma
    q = r / radius
    w = 0.0_dp
    if (q >= 1.0_dp) return
    if (kernel_id == kernel_wendland) then
      sigma = 7.0_dp / (pi * radius * radius)
      w = sigma * (1.0_dp - q)**4 * (1.0_dp + 4.0_dp * q)
    else
      sigma = 40.0_dp / (7.0_dp * pi * radius * radius)
      if (q < 0.5_dp) then
        w = sigma * (1.0_dp - 6.0_dp * q * q + 6.0_dp * q * q * q)
      else
        w = sigma * 2.0_dp * (1.0_dp - q)**3
      end if
    end if
  end function kernel_w

  !! Radial derivative dW/dr (r, R); zero at r = 0 and beyond the support.
  pure elemental function kernel_dwdr(kernel_id, r, radius) result(dw)
    integer(ip), intent(in) :: kernel_id
    real(dp), intent(in) :: r, radius
    real(dp) :: dw, q, sigma
    q = r / radius
    dw = 0.0_dp
    if (q >= 1.0_dp) return
    if (kernel_id == kernel_wendland) then
      sigma = 7.0_dp / (pi * radius * radius)
      dw = -sigma * 20.0_dp * q * (1.0_dp - q)**3 / radius
    else
      sigma = 40.0_dp / (7.0_dp * pi * radius * radius)
      if (q < 0.5_dp) then
        dw = sigma * (-12.0_dp * q + 18.0_dp * q * q) / radius
      else
        dw = -sigma * 6.0_dp * (1.0_dp - q)**2 / radius
      end if
    end if
  end function kernel_dwdr

  !! Normalisation c of W = c/R^2 f(q): 40/(7 pi) cubic spline, 7/pi Wendland C2.
  pure function kernel_norm(kernel_id) result(c)
    integer(ip), intent(in) :: kernel_id
    real(dp) :: c
    if (kernel_id == kernel_wendland) then
      c = 7.0_dp / pi
    else
      c = 40.0_dp / (7.0_dp * pi)
    end if
  end function kernel_norm

  !! Dimensionless shape f(q) and f'(q), q = r/R (zero for q >= 1), so that
  !! W = c/R^2 f(q) and dW/dr = c/R^3 f'(q) with c = kernel_norm: the pair loops
  !! keep 1/R and c/R^2, c/R^3 per particle and divide nothing per pair.
  pure elemental subroutine kernel_shape(kernel_id, q, f, df)
    integer(ip), intent(in) :: kernel_id
    real(dp), intent(in) :: q
    real(dp), intent(out) :: f, df
    real(dp) :: om
    f = 0.0_dp
    df = 0.0_dp
    if (q >= 1.0_dp) return
    om = 1.0_dp - q
    if (kernel_id == kernel_wendland) then
      f = om**4 * (1.0_dp + 4.0_dp * q)
      df = -20.0_dp * q * om**3
    else if (q < 0.5_dp) then
      f = 1.0_dp - 6.0_dp * q * q + 6.0_dp * q * q * q
      df = -12.0_dp * q + 18.0_dp * q * q
    else
      f = 2.0_dp * om**3
      df = -6.0_dp * om**2
    end if
  end subroutine kernel_shape

  !! kernel_shape without branches on q (for loops the compiler vectorises): q is clamped to 1,
  !! where both shapes and their slopes vanish; for q < 1 the same values as kernel_shape.
  pure elemental subroutine kernel_shape_clamped(kernel_id, q, f, df)
    integer(ip), intent(in) :: kernel_id
    real(dp), intent(in) :: q
    real(dp), intent(out) :: f, df
    real(dp) :: qc, om, f_in, f_out, df_in, df_out
    qc = min(q, 1.0_dp)
    om = 1.0_dp - qc
    if (kernel_id == kernel_wendland) then
      f = om**4 * (1.0_dp + 4.0_dp * qc)
      df = -20.0_dp * qc * om**3
    else
      ! both pieces evaluated, then selected (a select of values, not of expressions, if-converts)
      f_in = 1.0_dp - 6.0_dp * qc * qc + 6.0_dp * qc * qc * qc
      f_out = 2.0_dp * om**3
      df_in = -12.0_dp * qc + 18.0_dp * qc * qc
      df_out = -6.0_dp * om**2
      f = merge(f_in, f_out, qc < 0.5_dp)
      df = merge(df_in, df_out, qc < 0.5_dp)
    end if
  end subroutine kernel_shape_clamped

end module sph2d_kernels
