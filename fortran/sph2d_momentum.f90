!! sph2d_momentum: internal forces of the depth-integrated SPH balance.
!! With depth-integrated pressure p = rho N H^2 / 2 (N = normal gravity
!! factor, g cos^2(theta) on a plane, see sph2d_step) the pressure part is
!!   t_i = 1/2 sum_j V_j [N_i grad_i W(r_ij, R_i)/Omega_i + N_j grad_i W(r_ij, R_j)/Omega_j]  ~  grad(p)/(rho H),
!! (Omega: grad-h correction of a variable smoothing length, 1 when R is fixed),
!! antisymmetric in (i, j), so momentum is conserved exactly on a flat bed.
!! Artificial viscosity (Monaghan 1992, shallow-water form), approaching pairs only:
!!   Pi_ij = (-alpha c_ij mu_ij + beta mu_ij^2) / H_ij,  mu_ij = l_ij v_ij.x_ij / (r^2 + 0.01 l_ij^2),
!!   t_i += sum_j V_j Pi_ij grad_i Wbar_ij,  l = R/2, c = sqrt(N H).
!! The acceleration is -t_i before the projection onto the bed (sph2d_step). m/s^2.
module sph2d_momentum
  use sph2d_kinds, only: dp, ip, omp_min_n
  use sph2d_kernels, only: kernel_shape, kernel_norm
  use sph2d_neighbours, only: cell_grid, grid_ranges, max_ranges
  implicit none
  private
  public :: internal_force_sorted

contains

  !! gno = N/Omega and cs = sqrt(max(N, 0) H) per particle (sorted order);
  !! dW/dr = c/R^3 f'(r/R) with 1/R and c/R^3 kept per particle (kernel_shape).
  !! Loops run cell by cell (the block found once per cell); each particle's
  !! sum is taken by one thread in a fixed order: thread-count independent.
  subroutine internal_force_sorted(n, xs, ys, us, vs, vol, rad, hs, gno, cs, kernel_id, &
                                   av_alpha, av_beta, grid, tx, ty)
    integer(ip), intent(in) :: n, kernel_id
    real(dp), intent(in) :: xs(n), ys(n), us(n), vs(n), vol(n), rad(n), hs(n), gno(n), cs(n)
    real(dp), intent(in) :: av_alpha, av_beta
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: tx(n), ty(n)
    integer(ip) :: c, i, j, b, nr, jlo(max_ranges), jhi(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges), xi, yi, dx, dy, r2, r, ri, rij, dwi, dwj, f, vdotx, lij, muij, &
                cij, pij, ax, ay, fq, dfq, inv_r, cnorm
    real(dp), allocatable :: inv_rad(:), c3(:)
    logical :: av_on
    av_on = av_alpha > 0.0_dp .or. av_beta > 0.0_dp
    cnorm = kernel_norm(kernel_id)
    allocate(inv_rad(n), c3(n))
    !$omp parallel do if(n >= omp_min_n) schedule(static)
    do i = 1, n
      inv_rad(i) = 1.0_dp / rad(i)
      c3(i) = cnorm * inv_rad(i)**3
    end do
    !$omp end parallel do
    !$omp parallel do if(n >= omp_min_n) schedule(dynamic, 16) private(i, j, b, nr, jlo, jhi, sx, sy, xi, yi, dx, dy, r2, r, ri, &
    !$omp&   rij, dwi, dwj, f, vdotx, lij, muij, cij, pij, ax, ay, fq, dfq, inv_r)
    do c = 1, size(grid%start) - 1
      if (grid%start(c + 1) == grid%start(c)) cycle
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      do i = grid%start(c), grid%start(c + 1) - 1
        ri = rad(i)
        ax = 0.0_dp
        ay = 0.0_dp
        do b = 1, nr
          xi = xs(i) - sx(b)
          yi = ys(i) - sy(b)
          do j = jlo(b), jhi(b)
            dx = xi - xs(j)
            dy = yi - ys(j)
            r2 = dx * dx + dy * dy
            rij = max(ri, rad(j))
            if (r2 >= rij * rij .or. r2 <= 0.0_dp) cycle
            r = sqrt(r2)
            inv_r = 1.0_dp / r
            call kernel_shape(kernel_id, r * inv_rad(i), fq, dfq)
            dwi = c3(i) * dfq
            call kernel_shape(kernel_id, r * inv_rad(j), fq, dfq)
            dwj = c3(j) * dfq
            f = 0.5_dp * vol(j) * (gno(i) * dwi + gno(j) * dwj)
            vdotx = (us(i) - us(j)) * dx + (vs(i) - vs(j)) * dy
            if (vdotx < 0.0_dp .and. av_on) then
              lij = 0.25_dp * (ri + rad(j))
              muij = lij * vdotx / (r2 + 0.01_dp * lij * lij)
              cij = 0.5_dp * (cs(i) + cs(j))
              pij = (-av_alpha * cij * muij + av_beta * muij * muij) / (0.5_dp * (hs(i) + hs(j)))
              f = f + vol(j) * pij * 0.5_dp * (dwi + dwj)
            end if
            f = f * inv_r
            ax = ax + f * dx
            ay = ay + f * dy
          end do
        end do
        tx(i) = ax
        ty(i) = ay
      end do
    end do
    !$omp end parallel do
  end subroutine internal_force_sorted

end module sph2d_momentum
