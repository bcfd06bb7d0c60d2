!! sph2d_depth: flow depth by kernel summation.
!! A particle is a column of fixed volume V_j (m^3); the vertical depth at
!! particle i is H_i = sum_j V_j W(|x_i - x_j|, R_i) (plan-view kernel, m).
!! The same sum evaluated on a regular grid is the observation operator used
!! for tip, width and profiles, so model and exact solutions are compared
!! through the same smoothing.
module sph2d_depth
  use sph2d_kinds, only: dp, ip, omp_min_n
  use sph2d_kernels, only: kernel_w, kernel_dwdr, kernel_shape, kernel_shape_clamped, kernel_norm, kernel_cubic, &
                           kernel_wendland
  use sph2d_neighbours, only: cell_grid, grid_block, grid_ranges, grid_cover, max_ranges, block_pad, block_far, &
                              block_worth, block_copy, lane_join, cell_has_real, grid_open, row_window, window_min
  use sph2d_terrain, only: terrain_cos
  implicit none
  private
  public :: depth_grid, depth_pair_grid, depth_box, box_to_thickness, &
             wet_extent, depth_omega_sorted, radius_depth_omega_sorted, radius_clipped

contains

  !! Depth and grad-h factor in one sweep over the neighbours (the same sums as
  !! the depth and the Omega sum; the self term adds 0 to the Omega sum).
  !! Grad-h correction of a variable smoothing length R = k sqrt(V/H):
  !!   Omega_i = -1/(2 H_i) sum_j V_j r_ij dW/dr(r_ij, R_i)   (theory.md §1.2, converged form),
  !! bounded below by omega_min; 1 where R_i is clipped (then R does not follow H).
  !! Loops run cell by cell, so a cell's block is found once for all its
  !! particles; each particle's sums are taken by one thread in a fixed order,
  !! so the result does not depend on the number of threads.
  !! variable = .false.: omega = 1 (fixed smoothing length).
  !! Ghosts (sph2d_ghosts): the slots whose particle index grid%order(i) exceeds nreal are
  !! neighbours only (their hv, omega are not computed); a neighbour j is seen from i only where
  !! gsx(j) x_i + gsy(j) y_i >= gsc(j) (always for a real particle: 0, 0, -1).
  subroutine depth_omega_sorted(n, xs, ys, vol, rad, clipped, variable, kernel_id, grid, omega_min, &
                                nreal, gsx, gsy, gsc, hv, omega)
    integer(ip), intent(in) :: n, kernel_id, nreal
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad(n), omega_min, gsx(n), gsy(n), gsc(n)
    logical, intent(in) :: clipped(n), variable
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: hv(n), omega(n)
    integer(ip) :: c, i, nr, jlo(max_ranges), jhi(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges), ri, acc_h, acc_o, cnorm
    cnorm = kernel_norm(kernel_id)
    !$omp parallel do if(n >= omp_min_n) schedule(dynamic, 16) private(i, nr, jlo, jhi, sx, sy, ri, acc_h, acc_o)
    do c = 1, size(grid%start) - 1
      if (.not. cell_has_real(grid, c, nreal)) cycle     ! empty, or ghosts only (no sums of their own)
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      do i = grid%start(c), grid%start(c + 1) - 1
        if (grid%order(i) > nreal) cycle
        ri = rad(i)
        call block_sums(n, xs, ys, vol, nreal < n, gsx, gsy, gsc, i, ri, kernel_id, nr, jlo, jhi, sx, sy, &
                        acc_h, acc_o)
        call depth_omega(cnorm, 1.0_dp / ri, acc_h, acc_o, variable .and. .not. clipped(i), omega_min, hv(i), omega(i))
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
  pure subroutine depth_omega(cnorm, inv_ri, acc_h, acc_o, free, omega_min, h, omega)
    real(dp), intent(in) :: cnorm, inv_ri, acc_h, acc_o, omega_min
    logical, intent(in) :: free
    real(dp), intent(out) :: h, omega
    h = cnorm * inv_ri * inv_ri * acc_h
    if (free) then
      omega = max(-0.5_dp * (cnorm * inv_ri**3 * acc_o) / h, omega_min)
    else
      omega = 1.0_dp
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
  !! same order, same arithmetic as the two sweeps one after the other); in cells where a
  !! block copy pays (block_worth) over a copy of the block, branch-free and vectorised, with
  !! every candidate's distance kept between the two sums (radius_block: the same pairs, the
  !! sums in block_pad fixed lanes); on an open grid, in blocks of window_min slots or more, per
  !! particle only over the runs of the block's rows within reach (radius_rows).
  !! covered = .false. when a new R exceeds grid_cover of its cell: hv and omega of
  !! that particle are then not computed and the caller sweeps again on a grid
  !! for the new R. Each particle's sums are taken by one thread in a fixed order.
  !! Ghosts (nreal, gsx, gsy, gsc) as in depth_omega_sorted: their rad, hv, omega are left as they are.
  subroutine radius_depth_omega_sorted(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, grid, &
                                       omega_min, nreal, gsx, gsy, gsc, hv, omega, covered)
    integer(ip), intent(in) :: n, kernel_id, nreal
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad0(n), smoothing_k, rad_lo, rad_hi, omega_min
    real(dp), intent(in) :: gsx(n), gsy(n), gsc(n)
    real(dp), intent(inout) :: rad(n)
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: hv(n), omega(n)
    logical, intent(out) :: covered
    integer(ip), parameter :: nf = 8      ! columns of the block copy and its work columns
    integer(ip) :: c, nr, m, mp, mb, b, q, nb, jlo(max_ranges), jhi(max_ranges), off(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges)
    real(dp), parameter :: zero(max_ranges) = 0.0_dp
    real(dp), allocatable :: buf(:), blk(:, :)
    logical :: ok, sided, open_grid
    covered = .true.
    sided = nreal < n
    open_grid = grid_open(grid)
    !$omp parallel if(n >= omp_min_n) private(c, nr, m, mp, mb, b, q, nb, jlo, jhi, off, sx, sy, buf, blk, ok) &
    !$omp&   reduction(.and.:covered)
    allocate(buf(3 * 256))
    mb = 0
    !$omp do schedule(dynamic, 16)
    do c = 1, size(grid%start) - 1
      if (.not. cell_has_real(grid, c, nreal)) cycle     ! empty, or ghosts only (no sums of their own)
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      m = sum(jhi(1:nr) - jlo(1:nr) + 1)
      if (open_grid .and. m >= window_min .and. block_worth(grid%start(c + 1) - grid%start(c), nr)) then
        ! open grid: each row's copy followed by block_pad - 1 far slots, read per particle only
        ! over the run of cells within reach (row_window)
        mp = m + nr * (block_pad - 1)
        if (mp > mb) then
          if (mb > 0) deallocate(blk)
          mb = max(2 * mp, 64)
          allocate(blk(mb, nf))
        end if
        q = 0
        do b = 1, nr
          nb = jhi(b) - jlo(b) + 1
          off(b) = q - jlo(b) + 1                 ! slot j of row b is copied to off(b) + j
          blk(q + 1:q + nb, 1) = xs(jlo(b):jhi(b))
          blk(q + 1:q + nb, 2) = ys(jlo(b):jhi(b))
          blk(q + 1:q + nb, 3) = vol(jlo(b):jhi(b))
          blk(q + nb + 1:q + nb + block_pad - 1, 1) = block_far
          blk(q + nb + 1:q + nb + block_pad - 1, 2:3) = 0.0_dp
          if (sided) then
            blk(q + 1:q + nb, 4) = gsx(jlo(b):jhi(b))
            blk(q + 1:q + nb, 5) = gsy(jlo(b):jhi(b))
            blk(q + 1:q + nb, 6) = gsc(jlo(b):jhi(b))
            blk(q + nb + 1:q + nb + block_pad - 1, 4:5) = 0.0_dp
            blk(q + nb + 1:q + nb + block_pad - 1, 6) = -1.0_dp
          end if
          q = q + nb + block_pad - 1
        end do
        call radius_rows(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, omega_min, nreal, &
                         grid, c, nr, off, grid_cover(grid, c), sided, mp, blk(1:mp, 1), blk(1:mp, 2), &
                         blk(1:mp, 3), blk(1:mp, 4), blk(1:mp, 5), blk(1:mp, 6), blk(1:mp, 7), blk(1:mp, 8), &
                         hv, omega, ok)
      else if (block_worth(grid%start(c + 1) - grid%start(c), nr)) then
        mp = ((m + block_pad - 1) / block_pad) * block_pad
        if (mp > mb) then
          if (mb > 0) deallocate(blk)
          mb = max(2 * mp, 64)
          allocate(blk(mb, nf))
        end if
        ! the candidates in i's image (x_j + s), their volume; with ghosts their half-plane
        ! (moved with the image: gsx (x - sx) + gsy (y - sy) >= gsc  <=>  gsx x + gsy y >= gsc + gsx sx + gsy sy)
        call block_copy(n, nr, jlo, jhi, xs, sx, m, blk(1:m, 1))
        call block_copy(n, nr, jlo, jhi, ys, sy, m, blk(1:m, 2))
        call block_copy(n, nr, jlo, jhi, vol, zero, m, blk(1:m, 3))
        blk(m + 1:mp, 1) = block_far
        blk(m + 1:mp, 2:3) = 0.0_dp
        if (sided) then
          call block_copy(n, nr, jlo, jhi, gsx, zero, m, blk(1:m, 4))
          call block_copy(n, nr, jlo, jhi, gsy, zero, m, blk(1:m, 5))
          q = 0
          do b = 1, nr
            nb = jhi(b) - jlo(b) + 1
            blk(q + 1:q + nb, 6) = gsc(jlo(b):jhi(b)) + gsx(jlo(b):jhi(b)) * sx(b) + gsy(jlo(b):jhi(b)) * sy(b)
            q = q + nb
          end do
          blk(m + 1:mp, 4:5) = 0.0_dp
          blk(m + 1:mp, 6) = -1.0_dp
        end if
        call radius_block(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, omega_min, nreal, &
                          grid%order, grid%start(c), grid%start(c + 1) - 1, grid_cover(grid, c), sided, mp, &
                          blk(1:mp, 1), blk(1:mp, 2), blk(1:mp, 3), blk(1:mp, 4), blk(1:mp, 5), blk(1:mp, 6), &
                          blk(1:mp, 7), blk(1:mp, 8), hv, omega, ok)
      else
        if (3 * m > size(buf)) then
          deallocate(buf)
          allocate(buf(6 * m))
        end if
        call radius_cell(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, omega_min, &
                         nreal, grid%order, gsx, gsy, gsc, &
                         grid%start(c), grid%start(c + 1) - 1, nr, jlo, jhi, sx, sy, grid_cover(grid, c), &
                         m, buf(1:m), buf(m + 1:2 * m), buf(2 * m + 1:3 * m), hv, omega, ok)
      end if
      covered = covered .and. ok
    end do
    !$omp end do
    deallocate(buf)
    if (mb > 0) deallocate(blk)
    !$omp end parallel
  end subroutine radius_depth_omega_sorted

  !! radius_block on an open grid, over a copy of the block's rows, each followed by block_pad - 1
  !! far slots without volume (slot j of row b at off(b) + j; the columns as radius_block's): per
  !! particle and row only the run of cells that can hold a candidate closer than the radius
  !! (row_window), in groups of block_pad consecutive copies, branch-free (candidates of the row's other
  !! cells, and the far slots, add zero). Pass 1 with R_in over the runs within keep = min(cover,
  !! keep_ratio R_in) keeps each candidate's r and seen volume (pr, pv); the new R is summed over them
  !! when it is within keep, else over the runs for the new R. The same nonzero terms as
  !! radius_block; each sum in block_pad fixed lanes (lane_join): a fixed order.
  subroutine radius_rows(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, omega_min, nreal, &
                         grid, c, nr, off, cover, sided, mp, bx, by, bv, bgx, bgy, bgc, pr, pv, hv, omega, ok)
    integer(ip), intent(in) :: n, kernel_id, nreal, c, nr, off(nr), mp
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad0(n), smoothing_k, rad_lo, rad_hi, omega_min, cover
    type(cell_grid), intent(in) :: grid
    logical, intent(in) :: sided
    real(dp), intent(in) :: bx(mp), by(mp), bv(mp), bgx(mp), bgy(mp), bgc(mp)
    real(dp), intent(inout) :: rad(n), hv(n), omega(n)
    real(dp), intent(out) :: pr(mp), pv(mp)
    logical, intent(out) :: ok
    ! callgrind, the sets' flume at 5 mm to 1 s: with 1.25 the whole run took 3.7 % more, with 1.03 1.0 % less
    real(dp), parameter :: keep_ratio = 1.1_dp
    integer(ip) :: i, b, lo, hi, qa(max_ranges), qn(max_ranges)
    real(dp) :: ri, inv_ri, keep, acc_h, acc_o, cnorm, lh(block_pad), lo8(block_pad), th(block_pad), &
                to(block_pad)
    cnorm = kernel_norm(kernel_id)
    ok = .true.
    do i = grid%start(c), grid%start(c + 1) - 1
      if (grid%order(i) > nreal) cycle
      ri = rad(i)
      inv_ri = 1.0_dp / ri
      keep = min(cover, keep_ratio * ri)
      ! depth with the radius passed in, over the runs within keep (r and seen volume kept)
      th = 0.0_dp
      do b = 1, nr
        call row_window(grid, c, b, xs(i), ys(i), keep, lo, hi)
        qa(b) = off(b) + lo
        qn(b) = ((hi - lo + block_pad) / block_pad) * block_pad     ! 0 when lo > hi
        if (qn(b) == 0) cycle
        call run_distances(qn(b), xs(i), ys(i), inv_ri, sided, kernel_id, bx(qa(b):), by(qa(b):), bv(qa(b):), &
                           bgx(qa(b):), bgy(qa(b):), bgc(qa(b):), pr(qa(b):), pv(qa(b):), lh)
        th = th + lh
      end do
      acc_h = lane_join(th)
      ri = min(max(smoothing_k * sqrt(vol(i) / (cnorm * inv_ri * inv_ri * acc_h)), rad_lo * rad0(i)), rad_hi * rad0(i))
      rad(i) = ri
      inv_ri = 1.0_dp / ri
      if (ri > cover) then
        ok = .false.         ! pairs beyond the block: the caller sweeps again
        acc_h = 1.0_dp
        acc_o = 0.0_dp
      else
        if (ri > keep) then  ! beyond the runs of pass 1: the runs for the new R
          do b = 1, nr
            call row_window(grid, c, b, xs(i), ys(i), ri, lo, hi)
            qa(b) = off(b) + lo
            qn(b) = ((hi - lo + block_pad) / block_pad) * block_pad
            if (qn(b) == 0) cycle
            call run_distances(qn(b), xs(i), ys(i), inv_ri, sided, kernel_id, bx(qa(b):), by(qa(b):), &
                               bv(qa(b):), bgx(qa(b):), bgy(qa(b):), bgc(qa(b):), pr(qa(b):), pv(qa(b):), lh)
          end do
        end if
        ! depth and Omega with the new radius over the runs' kept r and seen volume
        th = 0.0_dp
        to = 0.0_dp
        do b = 1, nr
          if (qn(b) == 0) cycle
          if (sided) then
            call run_terms(qn(b), inv_ri, pr(qa(b):), pv(qa(b):), kernel_id, lh, lo8)
          else
            call run_terms(qn(b), inv_ri, pr(qa(b):), bv(qa(b):), kernel_id, lh, lo8)
          end if
          th = th + lh
          to = to + lo8
        end do
        acc_h = lane_join(th)
        acc_o = lane_join(to)
      end if
      call depth_omega(cnorm, inv_ri, acc_h, acc_o, .not. radius_clipped(ri, rad0(i), rad_lo, rad_hi), omega_min, &
                       hv(i), omega(i))
    end do
  end subroutine radius_rows

  !! block_terms of one run for either kernel (the kernel a constant in each call).
  pure subroutine run_terms(mq, inv_ri, pr, pv, kernel_id, lh, lo)
    integer(ip), intent(in) :: mq, kernel_id
    real(dp), intent(in) :: inv_ri, pr(mq), pv(mq)
    real(dp), intent(out) :: lh(block_pad), lo(block_pad)
    if (kernel_id == kernel_wendland) then
      call block_terms(mq, inv_ri, pr, pv, kernel_wendland, lh, lo)
    else
      call block_terms(mq, inv_ri, pr, pv, kernel_cubic, lh, lo)
    end if
  end subroutine run_terms

  !! One run of mq (a multiple of block_pad) block copies seen from (xi, yi): each candidate's r (pr)
  !! and, where sided, seen volume (pv: bv, 0 for a ghost seen from behind its wall; not written otherwise),
  !! and the depth terms pv f(r inv_ri) summed into the lanes lh. Branch-free.
  pure subroutine run_distances(mq, xi, yi, inv_ri, sided, kernel_id, bx, by, bv, bgx, bgy, bgc, pr, pv, lh)
    integer(ip), intent(in) :: mq, kernel_id
    real(dp), intent(in) :: xi, yi, inv_ri
    logical, intent(in) :: sided
    real(dp), intent(in) :: bx(mq), by(mq), bv(mq), bgx(mq), bgy(mq), bgc(mq)
    real(dp), intent(out) :: pr(mq), lh(block_pad)
    real(dp), intent(inout) :: pv(mq)
    integer(ip) :: q
    if (sided) then
      do q = 1, mq
        pv(q) = merge(bv(q), 0.0_dp, bgx(q) * xi + bgy(q) * yi >= bgc(q))
      end do
      if (kernel_id == kernel_wendland) then
        call block_distances(mq, xi, yi, inv_ri, bx, by, pv, kernel_wendland, pr, lh)
      else
        call block_distances(mq, xi, yi, inv_ri, bx, by, pv, kernel_cubic, pr, lh)
      end if
    else if (kernel_id == kernel_wendland) then
      call block_distances(mq, xi, yi, inv_ri, bx, by, bv, kernel_wendland, pr, lh)
    else
      call block_distances(mq, xi, yi, inv_ri, bx, by, bv, kernel_cubic, pr, lh)
    end if
  end subroutine run_distances

  !! radius_cell for a cell where the copy pays (block_worth), over a copy of its block (the mp
  !! candidates bx, by in i's image with their volume bv and visibility half-plane bgx, bgy, bgc
  !! moved with them; mp a multiple of block_pad, the padding far away with no volume): per particle,
  !! branch-free loops over every candidate that the compiler vectorises, the kernel clamped at
  !! q = 1 so that a candidate beyond R, unseen or padding adds zero; r of each candidate is kept
  !! (pr) for the sums with the new R, and with ghosts the seen volume (pv). Every sum is taken in
  !! block_pad partial sums (candidate q into lane mod(q - 1, 8) + 1), joined by lane_join:
  !! a fixed order. pr, pv: work columns.
  subroutine radius_block(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, omega_min, nreal, &
                          order, ilo, ihi, cover, sided, mp, bx, by, bv, bgx, bgy, bgc, pr, pv, hv, omega, ok)
    integer(ip), intent(in) :: n, kernel_id, nreal, order(n), ilo, ihi, mp
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad0(n), smoothing_k, rad_lo, rad_hi, omega_min, cover
    logical, intent(in) :: sided
    real(dp), intent(in) :: bx(mp), by(mp), bv(mp), bgx(mp), bgy(mp), bgc(mp)
    real(dp), intent(inout) :: rad(n), hv(n), omega(n)
    real(dp), intent(out) :: pr(mp), pv(mp)
    logical, intent(out) :: ok
    integer(ip) :: i, q
    real(dp) :: ri, inv_ri, acc_h, acc_o, cnorm, lh(block_pad), lo(block_pad)
    cnorm = kernel_norm(kernel_id)
    ok = .true.
    do i = ilo, ihi
      if (order(i) > nreal) cycle
      ! depth with the radius passed in
      ri = rad(i)
      inv_ri = 1.0_dp / ri
      if (sided) then       ! the volume of the candidates seen from i (ghosts from their parent's side)
        do q = 1, mp
          pv(q) = merge(bv(q), 0.0_dp, bgx(q) * xs(i) + bgy(q) * ys(i) >= bgc(q))
        end do
      end if
      if (kernel_id == kernel_wendland) then
        if (sided) then
          call block_distances(mp, xs(i), ys(i), inv_ri, bx, by, pv, kernel_wendland, pr, lh)
        else
          call block_distances(mp, xs(i), ys(i), inv_ri, bx, by, bv, kernel_wendland, pr, lh)
        end if
      else
        if (sided) then
          call block_distances(mp, xs(i), ys(i), inv_ri, bx, by, pv, kernel_cubic, pr, lh)
        else
          call block_distances(mp, xs(i), ys(i), inv_ri, bx, by, bv, kernel_cubic, pr, lh)
        end if
      end if
      acc_h = lane_join(lh)
      ri = min(max(smoothing_k * sqrt(vol(i) / (cnorm * inv_ri * inv_ri * acc_h)), rad_lo * rad0(i)), rad_hi * rad0(i))
      rad(i) = ri
      ! depth and Omega with the new radius, over the same candidates
      inv_ri = 1.0_dp / ri
      if (ri <= cover) then
        if (kernel_id == kernel_wendland) then
          if (sided) then
            call block_terms(mp, inv_ri, pr, pv, kernel_wendland, lh, lo)
          else
            call block_terms(mp, inv_ri, pr, bv, kernel_wendland, lh, lo)
          end if
        else
          if (sided) then
            call block_terms(mp, inv_ri, pr, pv, kernel_cubic, lh, lo)
          else
            call block_terms(mp, inv_ri, pr, bv, kernel_cubic, lh, lo)
          end if
        end if
        acc_h = lane_join(lh)
        acc_o = lane_join(lo)
      else
        ok = .false.         ! pairs beyond the block: the caller sweeps again
        acc_h = 1.0_dp
        acc_o = 0.0_dp
      end if
      call depth_omega(cnorm, inv_ri, acc_h, acc_o, .not. radius_clipped(ri, rad0(i), rad_lo, rad_hi), omega_min, &
                       hv(i), omega(i))
    end do
  end subroutine radius_block

  !! Per candidate q of a block copy seen from (xi, yi): its distance pr(q), and the depth terms
  !! pv f(pr/R) (inv_ri = 1/R; pv the volume, 0 where not seen) summed into the lanes lh.
  !! Branch-free, mp a multiple of block_pad: the loop vectorises without a remainder.
  pure subroutine block_distances(mp, xi, yi, inv_ri, bx, by, pv, kernel_id, pr, lh)
    integer(ip), intent(in) :: mp, kernel_id
    real(dp), intent(in) :: xi, yi, inv_ri
    real(dp), intent(in) :: bx(mp), by(mp), pv(mp)
    real(dp), intent(out) :: pr(mp), lh(block_pad)
    integer(ip) :: q0, k, q
    real(dp) :: dx, dy, f, df
    lh = 0.0_dp
    !GCC$ novector
    do q0 = 0, mp - block_pad, block_pad
      !GCC$ unroll 1
      do k = 1, block_pad       ! vectorised: the lanes side by side (not unrolled before that)
        q = q0 + k
        dx = xi - bx(q)
        dy = yi - by(q)
        pr(q) = sqrt(dx * dx + dy * dy)
        call kernel_shape_clamped(kernel_id, pr(q) * inv_ri, f, df)
        lh(k) = lh(k) + pv(q) * f
      end do
    end do
  end subroutine block_distances

  !! The depth and Omega terms pv f(q) and pv r f'(q), q = pr inv_ri, of every candidate, summed
  !! into the lanes lh, lo. Branch-free.
  pure subroutine block_terms(mp, inv_ri, pr, pv, kernel_id, lh, lo)
    integer(ip), intent(in) :: mp, kernel_id
    real(dp), intent(in) :: inv_ri, pr(mp), pv(mp)
    real(dp), intent(out) :: lh(block_pad), lo(block_pad)
    integer(ip) :: q0, k, q
    real(dp) :: f, df, r, v, ah(block_pad), ao(block_pad)
    ah = 0.0_dp
    ao = 0.0_dp
    !GCC$ novector
    do q0 = 0, mp - block_pad, block_pad
      !GCC$ unroll 1
      do k = 1, block_pad       ! vectorised: the lanes side by side (not unrolled before that)
        q = q0 + k
        r = pr(q)
        v = pv(q)
        call kernel_shape_clamped(kernel_id, r * inv_ri, f, df)
        ah(k) = ah(k) + v * f
        ao(k) = ao(k) + v * r * df
      end do
    end do
    lh = ah
    lo = ao
  end subroutine block_terms


  !! radius_depth_omega_sorted for the particles ilo..ihi of one cell, whose block
  !! (nr slot ranges, m slots) holds every pair closer than cover. The first pass
  !! keeps the pairs closer than min(cover, keep_ratio R_in) (pr2, pr, pv: r^2, r
  !! and V_j); a new R beyond that (a large change of R) takes its pairs from the
  !! block again: the same pairs in the same order, so the result is the same.
  !! Slots with order(i) > nreal (ghosts) are skipped; pairs count where seen (gsx, gsy, gsc).
  subroutine radius_cell(n, xs, ys, vol, rad, rad0, smoothing_k, rad_lo, rad_hi, kernel_id, omega_min, &
                         nreal, order, gsx, gsy, gsc, ilo, ihi, nr, jlo, jhi, sx, sy, cover, m, pr2, pr, pv, hv, omega, ok)
    integer(ip), intent(in) :: n, kernel_id, nreal, order(n), ilo, ihi, nr, jlo(nr), jhi(nr), m
    real(dp), intent(in) :: xs(n), ys(n), vol(n), rad0(n), smoothing_k, rad_lo, rad_hi, omega_min, sx(nr), sy(nr), cover
    real(dp), intent(in) :: gsx(n), gsy(n), gsc(n)
    real(dp), intent(inout) :: rad(n), hv(n), omega(n)
    real(dp), intent(out) :: pr2(m), pr(m), pv(m)
    logical, intent(out) :: ok
    real(dp), parameter :: keep_ratio = 1.1_dp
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
                       hv(i), omega(i))
    end do
  end subroutine radius_cell

  !! Depth on the grid points (gx0 + (a-1) gdx, gy0 + (c-1) gdy), flattened
  !! a + (c-1) gnx, by scattering each particle onto the points within R_j.
  subroutine depth_grid(n, x, y, vol, rad, kernel_id, gx0, gy0, gdx, gdy, gnx, gny, hgrid)
    integer(ip), intent(in) :: n, kernel_id, gnx, gny
    real(dp), intent(in) :: x(n), y(n), vol(n), rad(n), gx0, gy0, gdx, gdy
    real(dp), intent(out) :: hgrid(gnx * gny)
    integer(ip) :: j
    integer(ip), allocatable :: every(:)
    allocate(every(n))
    every = [(j, j = 1, n)]
    call depth_box(n, x, y, vol, rad, kernel_id, gx0, gy0, gdx, gdy, gnx, gny, 1_ip, gnx, 1_ip, gny, &
                   n, every, hgrid)
  end subroutine depth_grid

  !! Grid index range [lo, hi] (clipped to [1, m]) of the points within R of the coordinate p
  !! on the axis g0 + (a-1) gd: the box a particle scatters onto, along one axis.
  pure subroutine axis_reach(p, r, g0, gd, m, lo, hi)
    real(dp), intent(in) :: p, r, g0, gd
    integer(ip), intent(in) :: m
    integer(ip), intent(out) :: lo, hi
    lo = max(1_ip, int(ceiling((p - r - g0) / gd), ip) + 1)
    hi = min(m, int(floor((p + r - g0) / gd), ip) + 1)
  end subroutine axis_reach

  !! The depth sum of depth_grid on the box [a1, a2] x [c1, c2] of the grid (hbox flattened
  !! (a - a1 + 1) + (c - c1) (a2 - a1 + 1)) from the particles list(1:m), ascending. Every
  !! point gets the same terms in the same order as over the whole grid from all particles
  !! (the list must hold every particle whose box meets this one), so the values are equal bit
  !! for bit: the observation operator's field can be evaluated where it is needed only.
  subroutine depth_box(n, x, y, vol, rad, kernel_id, gx0, gy0, gdx, gdy, gnx, gny, a1, a2, c1, c2, &
                       m, list, hbox)
    integer(ip), intent(in) :: n, kernel_id, gnx, gny, a1, a2, c1, c2, m, list(m)
    real(dp), intent(in) :: x(n), y(n), vol(n), rad(n), gx0, gy0, gdx, gdy
    real(dp), intent(out) :: hbox((a2 - a1 + 1) * (c2 - c1 + 1))
    integer(ip) :: p, j, c, alo, ahi, clo, chi, w, k
    real(dp) :: wrow(gnx)
    hbox = 0.0_dp
    w = a2 - a1 + 1
    do p = 1, m
      j = list(p)
      call axis_reach(x(j), rad(j), gx0, gdx, gnx, alo, ahi)
      call axis_reach(y(j), rad(j), gy0, gdy, gny, clo, chi)
      alo = max(alo, a1)
      ahi = min(ahi, a2)
      if (alo > ahi) cycle
      do c = max(clo, c1), min(chi, c2)
        call kernel_row(kernel_id, alo, ahi, gx0, gdx, x(j), gy0 + real(c - 1, dp) * gdy - y(j), rad(j), wrow)
        k = (c - c1) * w - a1 + 1      ! hbox's index of grid point (a, c) is k + a
        hbox(k + alo:k + ahi) = hbox(k + alo:k + ahi) + vol(j) * wrow(alo:ahi)
      end do
    end do
  end subroutine depth_box

  !! depth_grid's sum with the volumes vol and, in the same pass, with the weights vs (the numerator
  !! of a depth-weighted mean, as the hazard maps' speed): each equal bit for bit to depth_grid's with
  !! vol and with vs (the same terms in the same order), at one kernel evaluation per point.
  subroutine depth_pair_grid(n, x, y, vol, vs, rad, kernel_id, gx0, gy0, gdx, gdy, gnx, gny, hgrid, fgrid)
    integer(ip), intent(in) :: n, kernel_id, gnx, gny
    real(dp), intent(in) :: x(n), y(n), vol(n), vs(n), rad(n), gx0, gy0, gdx, gdy
    real(dp), intent(out) :: hgrid(gnx * gny), fgrid(gnx * gny)
    integer(ip) :: j, c, k, alo, ahi, clo, chi
    real(dp) :: w(gnx)
    hgrid = 0.0_dp
    fgrid = 0.0_dp
    do j = 1, n
      call axis_reach(x(j), rad(j), gx0, gdx, gnx, alo, ahi)
      call axis_reach(y(j), rad(j), gy0, gdy, gny, clo, chi)
      do c = clo, chi
        call kernel_row(kernel_id, alo, ahi, gx0, gdx, x(j), gy0 + real(c - 1, dp) * gdy - y(j), rad(j), w)
        k = (c - 1) * gnx
        hgrid(k + alo:k + ahi) = hgrid(k + alo:k + ahi) + vol(j) * w(alo:ahi)
        fgrid(k + alo:k + ahi) = fgrid(k + alo:k + ahi) + vs(j) * w(alo:ahi)
      end do
    end do
  end subroutine depth_pair_grid

  !! W of the points alo..ahi of one grid row (x = gx0 + (a-1) gdx, at dy from the particle at xj, its
  !! radius rj) into w(alo:ahi): kernel_w's terms (so the sums are the same bit for bit) written out per
  !! kernel without a branch, so that the row vectorises; 0 beyond R, which then adds nothing.
  pure subroutine kernel_row(kernel_id, alo, ahi, gx0, gdx, xj, dy, rj, w)
    integer(ip), intent(in) :: kernel_id, alo, ahi
    real(dp), intent(in) :: gx0, gdx, xj, dy, rj
    real(dp), intent(inout) :: w(:)
    integer(ip) :: a
    real(dp) :: dx, r2, q, sigma, wc
    sigma = kernel_w(kernel_id, 0.0_dp, rj)     ! W(0) = the kernel's c / R^2, exactly
    if (kernel_id == kernel_wendland) then
      do a = alo, ahi
        dx = gx0 + real(a - 1, dp) * gdx - xj
        r2 = dx * dx + dy * dy
        q = sqrt(r2) / rj
        w(a) = merge(sigma * (1.0_dp - q)**4 * (1.0_dp + 4.0_dp * q), 0.0_dp, r2 < rj * rj .and. q < 1.0_dp)
      end do
    else
      do a = alo, ahi
        dx = gx0 + real(a - 1, dp) * gdx - xj
        r2 = dx * dx + dy * dy
        q = sqrt(r2) / rj
        wc = merge(sigma * (1.0_dp - 6.0_dp * q * q + 6.0_dp * q * q * q), sigma * 2.0_dp * (1.0_dp - q)**3, &
                   q < 0.5_dp)
        w(a) = merge(wc, 0.0_dp, r2 < rj * rj .and. q < 1.0_dp)
      end do
    end if
  end subroutine kernel_row


  !! Bed-normal thickness from the vertical depth on the box [a1, a2] x [c1, c2] of the grid
  !! gx x gy, in place: times cos(theta) of the DEM where there is mass and the point lies on
  !! the DEM (the rule of thickness_on_grid, point by point).
  subroutine box_to_thickness(gnx, gny, gx, gy, a1, a2, c1, c2, nx, ny, x0, y0, dx, dy, zx, zy, hbox)
    integer(ip), intent(in) :: gnx, gny, a1, a2, c1, c2, nx, ny
    real(dp), intent(in) :: gx(gnx), gy(gny), x0, y0, dx, dy, zx(nx * ny), zy(nx * ny)
    real(dp), intent(inout) :: hbox((a2 - a1 + 1) * (c2 - c1 + 1))
    integer(ip) :: a, c, k
    real(dp) :: x1, y1
    x1 = x0 + real(nx - 1, dp) * dx
    y1 = y0 + real(ny - 1, dp) * dy
    do c = c1, c2
      if (gy(c) < y0 .or. gy(c) > y1) cycle
      do a = a1, a2
        k = a - a1 + 1 + (c - c1) * (a2 - a1 + 1)
        if (hbox(k) > 0.0_dp .and. gx(a) >= x0 .and. gx(a) <= x1) then
          hbox(k) = hbox(k) * terrain_cos(nx, ny, x0, y0, dx, dy, zx, zy, gx(a), gy(c))
        end if
      end do
    end do
  end subroutine box_to_thickness

  !! The wet region {thickness > thr} of the thickness field on the grid gx x gy (the one
  !! thickness_on_grid fills): its last column a_last and its first and last rows c_first,
  !! c_last (all 0 when nothing is wet), which is all the tip and the width read. Equal to
  !! scanning the whole field, without filling it: the grid is cut into tiles of tile x tile
  !! points; an upper bound of the depth on each tile (each particle's kernel at the tile's
  !! nearest point, which the thickness cannot exceed since cos <= 1) marks the tiles that
  !! cannot be wet; the others are evaluated exactly (depth_box, so bit for bit the field's
  !! values) from the outside in, only until the extreme wet column and rows are found.
  subroutine wet_extent(n, x, y, vol, rad, kernel_id, gnx, gny, gx, gy, gdx, gdy, &
                        nx, ny, x0, y0, dx, dy, zx, zy, thr, a_last, c_first, c_last)
    integer(ip), intent(in) :: n, kernel_id, gnx, gny, nx, ny
    real(dp), intent(in) :: x(n), y(n), vol(n), rad(n), gx(gnx), gy(gny), gdx, gdy
    real(dp), intent(in) :: x0, y0, dx, dy, zx(nx * ny), zy(nx * ny), thr
    integer(ip), intent(out) :: a_last, c_first, c_last
    integer(ip), parameter :: tile = 8
    real(dp), parameter :: slack = 1.0e-6_dp     ! bound vs the summed field: round-off is ~1e-12 of it
    real(dp), allocatable :: bound(:)
    integer(ip), allocatable :: start(:), fill(:), list(:), wet(:, :)
    logical, allocatable :: done(:)
    integer(ip) :: ntx, nty, j, alo, ahi, clo, chi, tx, ty, t
    real(dp) :: ddx, ddy
    ntx = (gnx + tile - 1) / tile
    nty = (gny + tile - 1) / tile
    allocate(bound(ntx * nty), start(ntx * nty + 1), fill(ntx * nty), done(ntx * nty), wet(3, ntx * nty))
    bound = 0.0_dp
    start = 0
    done = .false.
    do j = 1, n                       ! bounds, and how many particles each tile's list holds
      call axis_reach(x(j), rad(j), gx(1), gdx, gnx, alo, ahi)
      call axis_reach(y(j), rad(j), gy(1), gdy, gny, clo, chi)
      if (alo > ahi .or. clo > chi) cycle
      do ty = (clo - 1) / tile + 1, (chi - 1) / tile + 1
        ddy = nearest_gap(gy(1), gdy, y(j), max(clo, (ty - 1) * tile + 1), min(chi, ty * tile))
        do tx = (alo - 1) / tile + 1, (ahi - 1) / tile + 1
          t = tx + (ty - 1) * ntx
          start(t + 1) = start(t + 1) + 1
          ddx = nearest_gap(gx(1), gdx, x(j), max(alo, (tx - 1) * tile + 1), min(ahi, tx * tile))
          if (ddx * ddx + ddy * ddy < rad(j) * rad(j)) &
            bound(t) = bound(t) + vol(j) * kernel_w(kernel_id, sqrt(ddx * ddx + ddy * ddy), rad(j))
        end do
      end do
    end do
    start(1) = 1
    do t = 1, ntx * nty
      start(t + 1) = start(t + 1) + start(t)
    end do
    allocate(list(start(ntx * nty + 1) - 1))
    fill = start(1:ntx * nty)
    do j = 1, n                       ! the lists, each in ascending particle order
      call axis_reach(x(j), rad(j), gx(1), gdx, gnx, alo, ahi)
      call axis_reach(y(j), rad(j), gy(1), gdy, gny, clo, chi)
      if (alo > ahi .or. clo > chi) cycle
      do ty = (clo - 1) / tile + 1, (chi - 1) / tile + 1
        do tx = (alo - 1) / tile + 1, (ahi - 1) / tile + 1
          t = tx + (ty - 1) * ntx
          list(fill(t)) = j
          fill(t) = fill(t) + 1
        end do
      end do
    end do
    a_last = 0
    do tx = ntx, 1, -1                ! the last wet column: tile columns from the right
      do ty = 1, nty
        call visit(tx, ty)
        a_last = max(a_last, wet(1, tx + (ty - 1) * ntx))
      end do
      if (a_last > 0) exit
    end do
    c_first = 0
    c_last = 0
    if (a_last == 0) return
    c_first = gny + 1
    do ty = 1, nty                    ! the first wet row: tile rows from below
      do tx = 1, ntx
        call visit(tx, ty)
        if (wet(1, tx + (ty - 1) * ntx) > 0) c_first = min(c_first, wet(2, tx + (ty - 1) * ntx))
      end do
      if (c_first <= gny) exit
    end do
    do ty = nty, 1, -1                ! the last wet row: tile rows from above
      do tx = 1, ntx
        call visit(tx, ty)
        c_last = max(c_last, wet(3, tx + (ty - 1) * ntx))
      end do
      if (c_last > 0) exit
    end do

  contains

    !! Evaluate tile (tx, ty) once, unless its bound says it cannot be wet: wet(:, t) = its last
    !! wet column and its first and last wet rows (0 when it has none).
    subroutine visit(tx, ty)
      integer(ip), intent(in) :: tx, ty
      integer(ip) :: t, a1, a2, c1, c2, a, c
      real(dp) :: h(tile * tile)
      t = tx + (ty - 1) * ntx
      if (done(t)) return
      done(t) = .true.
      wet(:, t) = 0
      if (bound(t) * (1.0_dp + slack) + slack * thr < thr) return
      a1 = (tx - 1) * tile + 1
      a2 = min(gnx, tx * tile)
      c1 = (ty - 1) * tile + 1
      c2 = min(gny, ty * tile)
      call depth_box(n, x, y, vol, rad, kernel_id, gx(1), gy(1), gdx, gdy, gnx, gny, a1, a2, c1, c2, &
                     start(t + 1) - start(t), list(start(t):start(t + 1) - 1), h)
      call box_to_thickness(gnx, gny, gx, gy, a1, a2, c1, c2, nx, ny, x0, y0, dx, dy, zx, zy, h)
      wet(2, t) = gny + 1
      do c = c1, c2
        do a = a1, a2
          if (h(a - a1 + 1 + (c - c1) * (a2 - a1 + 1)) > thr) then
            wet(1, t) = max(wet(1, t), a)
            wet(2, t) = min(wet(2, t), c)
            wet(3, t) = max(wet(3, t), c)
          end if
        end do
      end do
      if (wet(1, t) == 0) wet(2, t) = 0
    end subroutine visit

  end subroutine wet_extent

  !! |distance| from p to the nearest of the grid coordinates g0 + (a-1) gd, a = lo..hi
  !! (0 when p lies between them): coordinates computed as the scatter computes them.
  pure real(dp) function nearest_gap(g0, gd, p, lo, hi)
    real(dp), intent(in) :: g0, gd, p
    integer(ip), intent(in) :: lo, hi
    real(dp) :: dlo, dhi
    dlo = g0 + real(lo - 1, dp) * gd - p
    dhi = g0 + real(hi - 1, dp) * gd - p
    if (dlo >= 0.0_dp) then
      nearest_gap = dlo
    else if (dhi <= 0.0_dp) then
      nearest_gap = -dhi
    else
      nearest_gap = 0.0_dp
    end if
  end function nearest_gap

end module sph2d_depth
