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
  use sph2d_kinds, only: dp, ip
  use sph2d_kernels, only: kernel_dwdr
  use sph2d_neighbours, only: cell_grid, grid_block
  implicit none
  private
  public :: internal_force_sorted

contains

  subroutine internal_force_sorted(n, xs, ys, us, vs, vol, rad, hs, om, gn, kernel_id, &
                                   av_alpha, av_beta, grid, tx, ty)
    integer(ip), intent(in) :: n, kernel_id
    real(dp), intent(in) :: xs(n), ys(n), us(n), vs(n), vol(n), rad(n), hs(n), om(n), gn(n)
    real(dp), intent(in) :: av_alpha, av_beta
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: tx(n), ty(n)
    integer(ip) :: i, j, b, nb, cells(9)
    real(dp) :: sx(9), sy(9), dx, dy, r2, r, rij, dwi, dwj, f, vdotx, lij, muij, cij, pij, ax, ay
    !$omp parallel do schedule(static) private(j, b, nb, cells, sx, sy, dx, dy, r2, r, rij, dwi, dwj, &
    !$omp&   f, vdotx, lij, muij, cij, pij, ax, ay)
    do i = 1, n
      ax = 0.0_dp
      ay = 0.0_dp
      call grid_block(grid, grid%cell(i), nb, cells, sx, sy)
      do b = 1, nb
        do j = grid%start(cells(b)), grid%start(cells(b) + 1) - 1
          dx = xs(i) - (xs(j) + sx(b))
          dy = ys(i) - (ys(j) + sy(b))
          r2 = dx * dx + dy * dy
          rij = max(rad(i), rad(j))
          if (r2 >= rij * rij .or. r2 <= 0.0_dp) cycle
          r = sqrt(r2)
          dwi = kernel_dwdr(kernel_id, r, rad(i))
          dwj = kernel_dwdr(kernel_id, r, rad(j))
          f = 0.5_dp * vol(j) * (gn(i) * dwi / om(i) + gn(j) * dwj / om(j))
          vdotx = (us(i) - us(j)) * dx + (vs(i) - vs(j)) * dy
          if (vdotx < 0.0_dp .and. (av_alpha > 0.0_dp .or. av_beta > 0.0_dp)) then
            lij = 0.25_dp * (rad(i) + rad(j))
            muij = lij * vdotx / (r2 + 0.01_dp * lij * lij)
            cij = 0.5_dp * (sqrt(max(gn(i), 0.0_dp) * hs(i)) + sqrt(max(gn(j), 0.0_dp) * hs(j)))
            pij = (-av_alpha * cij * muij + av_beta * muij * muij) / (0.5_dp * (hs(i) + hs(j)))
            f = f + vol(j) * pij * 0.5_dp * (dwi + dwj)
          end if
          ax = ax + f * dx / r
          ay = ay + f * dy / r
        end do
      end do
      tx(i) = ax
      ty(i) = ay
    end do
    !$omp end parallel do
  end subroutine internal_force_sorted

end module sph2d_momentum
