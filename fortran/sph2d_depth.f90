!! sph2d_depth: flow depth by kernel summation.
!! A particle is a column of fixed volume V_j (m^3); the vertical depth at
!! particle i is H_i = sum_j V_j W(|x_i - x_j|, R_i) (plan-view kernel, m).
!! The same sum evaluated on a regular grid is the observation operator used
!! for tip, width and profiles, so model and exact solutions are compared
!! through the same smoothing.
module sph2d_depth
  use sph2d_kinds, only: dp, ip, omp_min_n
  use sph2d_kernels, only: kernel_w, kernel_dwdr, kernel_shape, kernel_norm
  use sph2d_neighbours, only: cell_grid, grid_block, grid_ranges, grid_cover, max_ranges
  implicit none
  private
  public :: depth_grid, depth_omega_sorted, radius_depth_omega_sorted, radius_clipped

contains

  !! Depth and grad-h factor in one sweep over the neighbours (the same sums as
  !! the depth and the Omega sum; the self term adds 0 to the Omega sum).
  !! Grad-h correction of a variable smoothing length R = k sqrt(V/H):
  !!   Omega_i = -1/(2 H_i) sum_j V_j r_ij dW/dr(r_ij, R_i)   (theory.md §1.2, converged form),
  !! bounded below by omega_min; 1 where R_i is clipped (then R does not follow H).
  !! Loops run cell by cell, so a cell's block is found once for all its
  !! particles; each particle's sums are taken by one thread in a fixed order,
  !! so the result does not depend on the number of threads.
  !! variable = .false.: om = 1 (fixed smoothing length).
  !! Ghosts (sph2d_ghosts): the slots whose particle index grid%order(i) exceeds nreal are
  !! neighbours only (their hs, om are not computed); a neighbour j is seen from i only where
  !! gsx(j) x_i + gsy(j) y_i >= gsc(j) (always for a real particle: 0, 0, -1).
  subroutine depth_omega_sorted(n, xs, ys, vol, rad, clipped, variable, kernel_id, grid, omega_min, &
                                nreal, gsx, gsy, gsc, hs, om)
    integer(ip), intent(in) :: n, kernel_id, nreal
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad(n), omega_min, gsx(n), gsy(n), gsc(n)
    logical, intent(in) :: clipped(n), variable
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: hs(n), om(n)
    integer(ip) :: c, i, nr, jlo(max_ranges), jhi(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges), ri, acc_h, acc_o, cnorm
    cnorm = kernel_norm(kernel_id)
    !$omp parallel do if(n >= omp_min_n) schedule(dynamic, 16) private(i, nr, jlo, jhi, sx, sy, ri, acc_h, acc_o)
    do c = 1, size(grid%start) - 1
      if (grid%start(c + 1) == grid%start(c)) cycle
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      do i = grid%start(c), grid%start(c + 1) - 1
        if (grid%order(i) > nreal) cycle
        ri = rad(i)
        call block_sums(n, xs, ys, vol, nreal < n, gsx, gsy, gsc, i, ri, kernel_id, nr, jlo, jhi, sx, sy, &
                        acc_h, acc_o)
        call depth_omega(cnorm, 1.0_dp / ri, acc_h, acc_o, variable .and. .not. clipped(i), omega_min, hs(i), om(i))
      end do
    end do
    !$omp end parallel do
  end subroutine depth_omega_sorted

  !! The depth and Omega sums of particle i over its cell's block (nr slot ranges):
  !! acc_h = sum V_j f(q), acc_o = sum V_j r f'(q) over the pairs closer than ri,
  !! in slot order (so every caller gets the same sums bit for bit); a pair counts only where
  !! j is seen from i (gsx(j) x_i + gsy(j) y_i >= gsc(j): ghosts from their parent's side).
  !! sided = .false. (no ghosts): every neighbour is seen, the test is not made.
  pure subroutine block_sums(n, xs, ys, vol, sided, gsx, gsy, gsc, i, ri, kernel_id, nr, jlo, jhi, sx, sy, &
                             acc_h, acc_o)
    integer(ip), intent(in) :: n, i, kernel_id, nr, jlo(nr), jhi(nr)
    real(dp), intent(in) :: xs(n), ys(n), vol(n), gsx(n), gsy(n), gsc(n), ri, sx(nr), sy(nr)
    logical, intent(in) :: sided
    real(dp), intent(out) :: acc_h, acc_o
    integer(ip) :: b, j
    real(dp) :: xi, yi, dx, dy, r2, r, ri2, inv_ri, w, dw
    ri2 = ri * ri
    inv_ri = 1.0_dp / ri
    acc_h = 0.0_dp
    acc_o = 0.0_dp
    do b = 1, nr
      xi = xs(i) - sx(b)
      yi = ys(i) - sy(b)
      ! two copies of the loop: without ghosts no visibility test is made (it would cost a quarter)
      if (sided) then
        do j = jlo(b), jhi(b)
          dx = xi - xs(j)
          dy = yi - ys(j)
          r2 = dx * dx + dy * dy
          if (r2 < ri2 .and. gsx(j) * xi + gsy(j) * yi >= gsc(j)) then
            r = sqrt(r2)
            call kernel_shape(kernel_id, r * inv_ri, w, dw)
            acc_h = acc_h + vol(j) * w
            acc_o = acc_o + vol(j) * r * dw
          end if
        end do
      else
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
      end if
    end do
  end subroutine block_sums

  !! Depth and grad-h factor from the sums: H = c/R^2 sum V f(q) and
  !! Omega = max(-1/(2H) c/R^3 sum V r f'(q), omega_min) where R follows H (free), else 1.
  pure subroutine depth_omega(cnorm, inv_ri, acc_h, acc_o, free, omega_min, h, om)
    real(dp), intent(in) :: cnorm, inv_ri, acc_h, acc_o, omega_min
    logical, intent(in) :: free
    real(dp), intent(out) :: h, om
    h = cnorm * inv_ri * inv_ri * acc_h
    if (free) then
      om = max(-0.5_dp * (cnorm * inv_ri**3 * acc_o) / h, omega_min)
    else
      om = 1.0_dp
    end if
  end subroutine depth_omega

  !! A variable radius at a bound does not follow the depth (Omega = 1 there).
  pure elemental logical function radius_clipped(r, r0, lo, hi)
    real(dp), intent(in) :: r, r0, lo, hi
    radius_clipped = r <= lo * r0 * (1.0_dp + 1.0e-12_dp) .or. r >= hi * r0 * (1.0_dp - 1.0e-12_dp)
  end function radius_clipped

  !! Variable radius made consistent with the positions, then depth and Omega
  !! with it, in one pass over the cells: per particle, the depth with the radius
  !! passed in (the depth sum of depth_omega_sorted), R = k sqrt(V/H) clipped to [lo, hi] R0
  !! (returned in rad), then the depth and Omega of depth_omega_sorted with that R
  !! over the pairs of the first pass, kept in a buffer (radius_cell; same pairs,
  !! same order, same arithmetic as the two sweeps one after the other).
  !! covered = .false. when a new R exceeds grid_cover of its cell: hs and om of
  !! that particle are then not computed and the caller sweeps again on a grid
  !! for the new R. Each particle's sums are taken by one thread in a fixed order.
  !! Ghosts (nreal, gsx, gsy, gsc) as in depth_omega_sorted: their rad, hs, om are left as they are.
  subroutine radius_depth_omega_sorted(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, grid, &
                                       omega_min, nreal, gsx, gsy, gsc, hs, om, covered)
    integer(ip), intent(in) :: n, kernel_id, nreal
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad0(n), smoothing_k, rad_lo, rad_hi, omega_min
    real(dp), intent(in) :: gsx(n), gsy(n), gsc(n)
    real(dp), intent(inout) :: rad(n)
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: hs(n), om(n)
    logical, intent(out) :: covered
    integer(ip) :: c, nr, m, jlo(max_ranges), jhi(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges)
    real(dp), allocatable :: buf(:)
    logical :: ok
    covered = .true.
    !$omp parallel if(n >= omp_min_n) private(c, nr, m, jlo, jhi, sx, sy, buf, ok) reduction(.and.:covered)
    allocate(buf(3 * 256))
    !$omp do schedule(dynamic, 16)
    do c = 1, size(grid%start) - 1
      if (grid%start(c + 1) == grid%start(c)) cycle
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      m = sum(jhi(1:nr) - jlo(1:nr) + 1)
      if (3 * m > size(buf)) then
        deallocate(buf)
        allocate(buf(6 * m))
      end if
      call radius_cell(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, omega_min, &
                       nreal, grid%order, gsx, gsy, gsc, &
                       grid%start(c), grid%start(c + 1) - 1, nr, jlo, jhi, sx, sy, grid_cover(grid, c), &
                       m, buf(1:m), buf(m + 1:2 * m), buf(2 * m + 1:3 * m), hs, om, ok)
      covered = covered .and. ok
    end do
    !$omp end do
    deallocate(buf)
    !$omp end parallel
  end subroutine radius_depth_omega_sorted

  !! radius_depth_omega_sorted for the particles ilo..ihi of one cell, whose block
  !! (nr slot ranges, m slots) holds every pair closer than cover. The first pass
  !! keeps the pairs closer than min(cover, keep_ratio R_in) (pr2, pr, pv: r^2, r
  !! and V_j); a new R beyond that (a large change of R) takes its pairs from the
  !! block again: the same pairs in the same order, so the result is the same.
  !! Slots with order(i) > nreal (ghosts) are skipped; pairs count where seen (gsx, gsy, gsc).
  subroutine radius_cell(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, omega_min, &
                         nreal, order, gsx, gsy, gsc, ilo, ihi, nr, jlo, jhi, sx, sy, cover, m, pr2, pr, pv, hs, om, ok)
    integer(ip), intent(in) :: n, kernel_id, nreal, order(n), ilo, ihi, nr, jlo(nr), jhi(nr), m
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad0(n), smoothing_k, rad_lo, rad_hi, omega_min, sx(nr), sy(nr), cover
    real(dp), intent(in) :: gsx(n), gsy(n), gsc(n)
    real(dp), intent(inout) :: rad(n), hs(n), om(n)
    real(dp), intent(out) :: pr2(m), pr(m), pv(m)
    logical, intent(out) :: ok
    real(dp), parameter :: keep_ratio = 1.25_dp
    integer(ip) :: i, j, b, q, np
    real(dp) :: xi, yi, dx, dy, r2, r, ri, ri2, inv_ri, w, dw, acc_h, acc_o, cnorm, keep, keep2
    cnorm = kernel_norm(kernel_id)
    ok = .true.
    do i = ilo, ihi
      if (order(i) > nreal) cycle
      ! depth with the radius passed in (rad(i) only: the sums read no neighbour's radius)
      ri = rad(i)
      ri2 = ri * ri
      inv_ri = 1.0_dp / ri
      keep = min(cover, keep_ratio * ri)
      keep2 = keep * keep
      acc_h = 0.0_dp
      np = 0
      do b = 1, nr
        xi = xs(i) - sx(b)
        yi = ys(i) - sy(b)
        do j = jlo(b), jhi(b)
          dx = xi - xs(j)
          dy = yi - ys(j)
          r2 = dx * dx + dy * dy
          if (r2 < keep2 .and. gsx(j) * xi + gsy(j) * yi >= gsc(j)) then
            r = sqrt(r2)
            np = np + 1
            pr2(np) = r2
            pr(np) = r
            pv(np) = vol(j)
            if (r2 < ri2) then
              call kernel_shape(kernel_id, r * inv_ri, w, dw)
              acc_h = acc_h + vol(j) * w
            end if
          end if
        end do
      end do
      ri = min(max(smoothing_k * sqrt(vol(i) / (cnorm * inv_ri * inv_ri * acc_h)), rad_lo * rad0(i)), rad_hi * rad0(i))
      rad(i) = ri
      ! depth and Omega with the new radius: over the kept pairs, else over the block
      ri2 = ri * ri
      inv_ri = 1.0_dp / ri
      acc_h = 0.0_dp
      acc_o = 0.0_dp
      if (ri <= keep) then
        do q = 1, np
          if (pr2(q) < ri2) then
            call kernel_shape(kernel_id, pr(q) * inv_ri, w, dw)
            acc_h = acc_h + pv(q) * w
            acc_o = acc_o + pv(q) * pr(q) * dw
          end if
        end do
      else if (ri <= cover) then
        call block_sums(n, xs, ys, vol, nreal < n, gsx, gsy, gsc, i, ri, kernel_id, nr, jlo, jhi, sx, sy, &
                        acc_h, acc_o)
      else
        ok = .false.         ! pairs beyond the block: the caller sweeps again
        acc_h = 1.0_dp
      end if
      call depth_omega(cnorm, inv_ri, acc_h, acc_o, .not. radius_clipped(ri, rad0(i), rad_lo, rad_hi), omega_min, &
                       hs(i), om(i))
    end do
  end subroutine radius_cell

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
