!! sph2d_depth: flow depth by kernel summation.
!! A particle is a column of fixed volume V_j (m^3); the vertical depth at
!! particle i is H_i = sum_j V_j W(|x_i - x_j|, R_i) (plan-view kernel, m).
!! The same sum evaluated on a regular grid is the observation operator used
!! for tip, width and profiles, so model and exact solutions are compared
!! through the same smoothing.
module sph2d_depth
  use sph2d_kinds, only: dp, ip, omp_min_n
  use sph2d_kernels, only: kernel_w, kernel_dwdr, kernel_shape, kernel_norm
  use sph2d_neighbours, only: cell_grid, grid_block, grid_ranges, max_ranges
  implicit none
  private
  public :: depth_sorted, depth_grid, omega_sorted, depth_omega_sorted

contains

  !! Depth at sorted particles (arrays in the grid's sorted order): the depth
  !! sum of depth_omega_sorted alone, the same pairs in the same order (cell by
  !! cell over grid_ranges, so it honours the per-cell reach of an open grid),
  !! thread-count independent. The step's first sweep of a variable radius.
  subroutine depth_sorted(n, xs, ys, vol, rad, kernel_id, grid, hs)
    integer(ip), intent(in) :: n, kernel_id
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad(n)
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: hs(n)
    integer(ip) :: c, i, j, b, nr, jlo(max_ranges), jhi(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges), xi, yi, dx, dy, r2, ri, ri2, inv_ri, w, dw, acc_h, cnorm
    cnorm = kernel_norm(kernel_id)
    !$omp parallel do if(n >= omp_min_n) schedule(dynamic, 16) private(i, j, b, nr, jlo, jhi, sx, sy, xi, yi, dx, dy, r2, &
    !$omp&   ri, ri2, inv_ri, w, dw, acc_h)
    do c = 1, size(grid%start) - 1
      if (grid%start(c + 1) == grid%start(c)) cycle
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      do i = grid%start(c), grid%start(c + 1) - 1
        ri = rad(i)
        ri2 = ri * ri
        inv_ri = 1.0_dp / ri
        acc_h = 0.0_dp
        do b = 1, nr
          xi = xs(i) - sx(b)
          yi = ys(i) - sy(b)
          do j = jlo(b), jhi(b)
            dx = xi - xs(j)
            dy = yi - ys(j)
            r2 = dx * dx + dy * dy
            if (r2 < ri2) then
              call kernel_shape(kernel_id, sqrt(r2) * inv_ri, w, dw)
              acc_h = acc_h + vol(j) * w
            end if
          end do
        end do
        hs(i) = cnorm * inv_ri * inv_ri * acc_h
      end do
    end do
    !$omp end parallel do
  end subroutine depth_sorted

  !! Grad-h correction of a variable smoothing length R = k sqrt(V/H):
  !!   Omega_i = -1/(2 H_i) sum_j V_j r_ij dW/dr(r_ij, R_i)   (theory.md §1.2, converged form),
  !! bounded below by omega_min; 1 where R_i is clipped (then R does not follow H).
  subroutine omega_sorted(n, xs, ys, vol, rad, hs, clipped, kernel_id, grid, omega_min, om)
    integer(ip), intent(in) :: n, kernel_id
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad(n), hs(n), omega_min
    logical, intent(in) :: clipped(n)
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: om(n)
    integer(ip) :: i, j, b, nb, cells(9)
    real(dp) :: sx(9), sy(9), dx, dy, r2, r, ri, acc
    !$omp parallel do if(n >= omp_min_n) schedule(static) private(j, b, nb, cells, sx, sy, dx, dy, r2, r, ri, acc)
    do i = 1, n
      if (clipped(i)) then
        om(i) = 1.0_dp
        cycle
      end if
      ri = rad(i)
      acc = 0.0_dp
      call grid_block(grid, grid%cell(i), nb, cells, sx, sy)
      do b = 1, nb
        do j = grid%start(cells(b)), grid%start(cells(b) + 1) - 1
          dx = xs(i) - (xs(j) + sx(b))
          dy = ys(i) - (ys(j) + sy(b))
          r2 = dx * dx + dy * dy
          if (r2 < ri * ri .and. r2 > 0.0_dp) then
            r = sqrt(r2)
            acc = acc + vol(j) * r * kernel_dwdr(kernel_id, r, ri)
          end if
        end do
      end do
      om(i) = max(-0.5_dp * acc / hs(i), omega_min)
    end do
    !$omp end parallel do
  end subroutine omega_sorted

  !! Depth and grad-h factor in one sweep over the neighbours (the same sums as
  !! depth_sorted and omega_sorted; the self term adds 0 to the Omega sum).
  !! Loops run cell by cell, so a cell's block is found once for all its
  !! particles; each particle's sums are taken by one thread in a fixed order,
  !! so the result does not depend on the number of threads.
  !! variable = .false.: om = 1 (fixed smoothing length).
  subroutine depth_omega_sorted(n, xs, ys, vol, rad, clipped, variable, kernel_id, grid, omega_min, hs, om)
    integer(ip), intent(in) :: n, kernel_id
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad(n), omega_min
    logical, intent(in) :: clipped(n), variable
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: hs(n), om(n)
    integer(ip) :: c, i, j, b, nr, jlo(max_ranges), jhi(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges), xi, yi, dx, dy, r2, r, ri, ri2, inv_ri, w, dw, acc_h, acc_o, cnorm
    cnorm = kernel_norm(kernel_id)
    !$omp parallel do if(n >= omp_min_n) schedule(dynamic, 16) private(i, j, b, nr, jlo, jhi, sx, sy, xi, yi, dx, dy, r2, r, &
    !$omp&   ri, ri2, inv_ri, w, dw, acc_h, acc_o)
    do c = 1, size(grid%start) - 1
      if (grid%start(c + 1) == grid%start(c)) cycle
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      do i = grid%start(c), grid%start(c + 1) - 1
        ri = rad(i)
        ri2 = ri * ri
        inv_ri = 1.0_dp / ri
        acc_h = 0.0_dp
        acc_o = 0.0_dp
        do b = 1, nr
          xi = xs(i) - sx(b)
          yi = ys(i) - sy(b)
          do j = jlo(b), jhi(b)
            dx = xi - xs(j)
            dy = yi - ys(j)
            r2 = dx * dx + dy * dy
            if (r2 < ri2) then
              r = sqrt(r2)
              call kernel_shape(kernel_id, r * inv_ri, w, dw)
              acc_h = acc_h + vol(j) * w
              acc_o = acc_o + vol(j) * r * dw
            end if
          end do
        end do
        ! H = c/R^2 sum V f(q);  sum V r dW/dr = c/R^3 sum V r f'(q)
        hs(i) = cnorm * inv_ri * inv_ri * acc_h
        if (variable .and. .not. clipped(i)) then
          om(i) = max(-0.5_dp * (cnorm * inv_ri**3 * acc_o) / hs(i), omega_min)
        else
          om(i) = 1.0_dp
        end if
      end do
    end do
    !$omp end parallel do
  end subroutine depth_omega_sorted

  !! Depth on the grid points (gx0 + (a-1) gdx, gy0 + (c-1) gdy), flattened
  !! a + (c-1) gnx, by scattering each particle onto the points within R_j.
  subroutine depth_grid(n, x, y, vol, rad, kernel_id, gx0, gy0, gdx, gdy, gnx, gny, hgrid)
    integer(ip), intent(in) :: n, kernel_id, gnx, gny
    real(dp), intent(in) :: x(n), y(n), vol(n), rad(n), gx0, gy0, gdx, gdy
    real(dp), intent(out) :: hgrid(gnx * gny)
    integer(ip) :: j, a, c, alo, ahi, clo, chi
    real(dp) :: dx, dy, r2
    hgrid = 0.0_dp
    do j = 1, n
      alo = max(1_ip, int(ceiling((x(j) - rad(j) - gx0) / gdx), ip) + 1)
      ahi = min(gnx, int(floor((x(j) + rad(j) - gx0) / gdx), ip) + 1)
      clo = max(1_ip, int(ceiling((y(j) - rad(j) - gy0) / gdy), ip) + 1)
      chi = min(gny, int(floor((y(j) + rad(j) - gy0) / gdy), ip) + 1)
      do c = clo, chi
        dy = gy0 + real(c - 1, dp) * gdy - y(j)
        do a = alo, ahi
          dx = gx0 + real(a - 1, dp) * gdx - x(j)
          r2 = dx * dx + dy * dy
          if (r2 < rad(j) * rad(j)) then
            hgrid(a + (c - 1) * gnx) = hgrid(a + (c - 1) * gnx) + vol(j) * kernel_w(kernel_id, sqrt(r2), rad(j))
          end if
        end do
      end do
    end do
  end subroutine depth_grid

end module sph2d_depth
