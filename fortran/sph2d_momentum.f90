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
  use sph2d_kernels, only: kernel_shape_clamped, kernel_norm, kernel_cubic, kernel_wendland
  use sph2d_neighbours, only: cell_grid, grid_ranges, max_ranges, block_far, group_lanes, group_join, &
                              cell_has_real, grid_open, row_window, window_min
  implicit none
  private
  public :: internal_force_sorted

contains

  !! gno = N/Omega and cs = sqrt(max(N, 0) H) per particle (sorted order);
  !! dW/dr = c/R^3 f'(r/R) with 1/R and c/R^3 kept per particle (kernel_shape).
  !! Loops run cell by cell (the block found once per cell); each particle's
  !! sum is taken by one thread in a fixed order: thread-count independent.
  !! The candidates are read in place, per particle over slot ranges (run_force): the block's ranges
  !! on a periodic grid, on an open grid the run of each block row whose cells lie within max(R_i, the
  !! row's largest R) (row_window: at k = 4.5 about half the block). Each range in groups of
  !! group_lanes slots, branch-free with the lanes outside the range masked, a group with no lane in
  !! reach skipped after a short vectorised test; each sum in group_lanes fixed lanes (group_join).
  !! Cells of ghosts alone are skipped (cell_has_real).
  !! Ghosts (sph2d_ghosts): slots with grid%order(i) > nreal are neighbours only (tx = ty = 0
  !! there); a neighbour j acts on i only where gsx(j) x_i + gsy(j) y_i >= gsc(j) (0, 0, -1:
  !! a real particle, always).
  subroutine internal_force_sorted(n, xs, ys, us, vs, vol, rad, hv, gno, cs, kernel_id, &
                                   av_alpha, av_beta, grid, nreal, gsx, gsy, gsc, tx, ty)
    integer(ip), intent(in) :: n, kernel_id, nreal
    real(dp), intent(in) :: xs(n), ys(n), us(n), vs(n), vol(n), rad(n), hv(n), gno(n), cs(n)
    real(dp), intent(in) :: gsx(n), gsy(n), gsc(n)
    real(dp), intent(in) :: av_alpha, av_beta
    type(cell_grid), intent(in) :: grid
    real(dp), intent(out) :: tx(n), ty(n)
    integer(ip), parameter :: m = group_lanes
    real(dp) :: px(m), py(m), pu(m), pv(m), pvol(m), prad(m), phv(m), pg(m), pcs(m), pgx(m), pgy(m), pgc(m), &
                ptx(m), pty(m)
    if (n >= group_lanes) then
      call force_sweep(n, xs, ys, us, vs, vol, rad, hv, gno, cs, kernel_id, av_alpha, av_beta, grid, nreal, &
                       nreal < n, gsx, gsy, gsc, tx, ty)
      return
    end if
    ! fewer slots than one group reads: padded copies (far away, no volume, finite values)
    px = block_far; py = 0.0_dp; pu = 0.0_dp; pv = 0.0_dp; pvol = 0.0_dp; prad = 1.0_dp; phv = 1.0_dp
    pg = 0.0_dp; pcs = 0.0_dp; pgx = 0.0_dp; pgy = 0.0_dp; pgc = -1.0_dp
    px(1:n) = xs; py(1:n) = ys; pu(1:n) = us; pv(1:n) = vs; pvol(1:n) = vol; prad(1:n) = rad; phv(1:n) = hv
    pg(1:n) = gno; pcs(1:n) = cs; pgx(1:n) = gsx; pgy(1:n) = gsy; pgc(1:n) = gsc
    call force_sweep(m, px, py, pu, pv, pvol, prad, phv, pg, pcs, kernel_id, av_alpha, av_beta, grid, nreal, &
                     nreal < n, pgx, pgy, pgc, ptx, pty)
    tx = ptx(1:n)
    ty = pty(1:n)
  end subroutine internal_force_sorted

  !! internal_force_sorted over n >= group_lanes slots (the grid's slots may be fewer: 1..n read).
  subroutine force_sweep(n, xs, ys, us, vs, vol, rad, hv, gno, cs, kernel_id, av_alpha, av_beta, grid, nreal, &
                         sided, gsx, gsy, gsc, tx, ty)
    integer(ip), intent(in) :: n, kernel_id, nreal
    real(dp), intent(in) :: xs(n), ys(n), us(n), vs(n), vol(n), rad(n), hv(n), gno(n), cs(n)
    real(dp), intent(in) :: gsx(n), gsy(n), gsc(n)
    real(dp), intent(in) :: av_alpha, av_beta
    type(cell_grid), intent(in) :: grid
    logical, intent(in) :: sided
    real(dp), intent(out) :: tx(n), ty(n)
    integer(ip) :: c, i, b, nr, nw, w, jlo(max_ranges), jhi(max_ranges), wlo(max_ranges), whi(max_ranges), &
                   s0(max_ranges), ng(max_ranges), sl(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges), rowmax(max_ranges), cnorm, avs, ax(group_lanes), ay(group_lanes), &
                mlast(group_lanes, max_ranges)
    real(dp), allocatable :: inv_rad(:), c3(:)
    logical :: windows, per_particle
    avs = merge(0.0_dp, -huge(1.0_dp), av_alpha > 0.0_dp .or. av_beta > 0.0_dp)   ! no vdotx is below -huge
    cnorm = kernel_norm(kernel_id)
    allocate(inv_rad(n), c3(n))
    !$omp parallel do if(n >= omp_min_n) schedule(static)
    do i = 1, n
      inv_rad(i) = 1.0_dp / rad(i)
      c3(i) = cnorm * inv_rad(i)**3
    end do
    !$omp end parallel do
    ! open grids: in blocks of window_min slots or more, per particle only the run of each block row
    ! within max(R_i, the row's largest R) (grid%rcell: each cell's largest R, of the radii rad the grid
    ! was built or refitted for)
    windows = grid_open(grid) .and. allocated(grid%rcell)
    !$omp parallel do if(n >= omp_min_n) schedule(dynamic, 16) private(i, b, nr, nw, w, jlo, jhi, wlo, whi, &
    !$omp&   s0, ng, sl, sx, sy, rowmax, ax, ay, mlast, per_particle)
    do c = 1, size(grid%start) - 1
      if (.not. cell_has_real(grid, c, nreal)) then     ! empty, or ghosts only (no force of their own)
        tx(grid%start(c):grid%start(c + 1) - 1) = 0.0_dp
        ty(grid%start(c):grid%start(c + 1) - 1) = 0.0_dp
        cycle
      end if
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      per_particle = windows .and. sum(jhi(1:nr) - jlo(1:nr) + 1) >= window_min
      if (per_particle) then
        call row_max(grid, c, nr, rowmax)
      else                       ! the block's ranges, the same for every particle of the cell
        nw = nr
        call range_groups(n, nr, jlo, jhi, s0, ng, sl, mlast)
      end if
      do i = grid%start(c), grid%start(c + 1) - 1
        if (grid%order(i) > nreal) then
          tx(i) = 0.0_dp
          ty(i) = 0.0_dp
          cycle
        end if
        if (per_particle) then   ! shifts are zero on an open grid
          nw = 0
          do b = 1, nr
            call row_window(grid, c, b, xs(i), ys(i), max(rad(i), rowmax(b)), wlo(nw + 1), whi(nw + 1))
            if (wlo(nw + 1) <= whi(nw + 1)) nw = nw + 1
          end do
          call range_groups(n, nw, wlo, whi, s0, ng, sl, mlast)
        end if
        ax = 0.0_dp
        ay = 0.0_dp
        do w = 1, nw
          if (kernel_id == kernel_wendland) then
            if (sided) then
              call run_force(n, i, s0(w), ng(w), sl(w), mlast(:, w), sx(w), sy(w), xs, ys, us, vs, vol, rad, hv, &
                             gno, cs, inv_rad, c3, .true., gsx, gsy, gsc, kernel_wendland, avs, av_alpha, av_beta, &
                             ax, ay)
            else
              call run_force(n, i, s0(w), ng(w), sl(w), mlast(:, w), sx(w), sy(w), xs, ys, us, vs, vol, rad, hv, &
                             gno, cs, inv_rad, c3, .false., gsx, gsy, gsc, kernel_wendland, avs, av_alpha, av_beta, &
                             ax, ay)
            end if
          else
            if (sided) then
              call run_force(n, i, s0(w), ng(w), sl(w), mlast(:, w), sx(w), sy(w), xs, ys, us, vs, vol, rad, hv, &
                             gno, cs, inv_rad, c3, .true., gsx, gsy, gsc, kernel_cubic, avs, av_alpha, av_beta, &
                             ax, ay)
            else
              call run_force(n, i, s0(w), ng(w), sl(w), mlast(:, w), sx(w), sy(w), xs, ys, us, vs, vol, rad, hv, &
                             gno, cs, inv_rad, c3, .false., gsx, gsy, gsc, kernel_cubic, avs, av_alpha, av_beta, &
                             ax, ay)
            end if
          end if
        end do
        tx(i) = group_join(ax)
        ty(i) = group_join(ay)
      end do
    end do
    !$omp end parallel do
  end subroutine force_sweep

  !! The largest radius in each row of cell c's block on an open grid (grid%rcell: per cell).
  pure subroutine row_max(grid, c, nr, rowmax)
    type(cell_grid), intent(in) :: grid
    integer(ip), intent(in) :: c, nr
    real(dp), intent(out) :: rowmax(nr)
    integer(ip) :: b, ix, iy, m, row
    m = grid%reach(c)
    ix = mod(c - 1, grid%ncx) + 1
    iy = (c - 1) / grid%ncx + 1
    do b = 1, nr
      row = (max(1_ip, iy - m) + b - 2) * grid%ncx
      rowmax(b) = maxval(grid%rcell(row + max(1_ip, ix - m):row + min(grid%ncx, ix + m)))
    end do
  end subroutine row_max

  !! Slot ranges lo..hi in groups of group_lanes slots (run_force): range w from slot s0(w) + 1, ng(w)
  !! groups, the last moved back to start at sl(w) + 1 so as to end at slot n at most (n >= group_lanes),
  !! mlast(:, w) the mask of its lanes (0 on the range's slots not in an earlier group, block_far^2
  !! on the others).
  pure subroutine range_groups(n, nw, lo, hi, s0, ng, sl, mlast)
    integer(ip), intent(in) :: n, nw, lo(nw), hi(nw)
    integer(ip), intent(out) :: s0(nw), ng(nw), sl(nw)
    real(dp), intent(out) :: mlast(group_lanes, nw)
    integer(ip) :: w, k, g
    do w = 1, nw
      s0(w) = lo(w) - 1
      ng(w) = (hi(w) - lo(w) + group_lanes) / group_lanes
      g = s0(w) + group_lanes * (ng(w) - 1)     ! where the last group would start
      sl(w) = min(g, n - group_lanes)
      do k = 1, group_lanes
        mlast(k, w) = merge(0.0_dp, block_far * block_far, sl(w) + k > g .and. sl(w) + k <= hi(w))
      end do
    end do
  end subroutine range_groups

  !! The force on particle i from one slot range, read in place in ng groups of group_lanes
  !! consecutive slots (group g from slot s0 + group_lanes (g - 1) + 1; the last from sl + 1, moved
  !! back so as to end at slot n at most, with mlast added to its lanes' r^2: block_far^2 on the lanes
  !! outside the range, beyond every radius, a mask without a branch), added to the lanes ax, ay:
  !! pressure and, on approaching pairs (vdotx < avs), artificial viscosity, each candidate's term zero
  !! where r >= max(R_i, R_j), r = 0, the lane is masked or (sided) j is not seen from i (a ghost from
  !! behind its wall). A group with no lane closer than max(R_i, R_j) is skipped after a short
  !! vectorised test; the others are evaluated branch-free, the lanes one vector.
  pure subroutine run_force(n, i, s0, ng, sl, mlast, sx, sy, xs, ys, us, vs, vol, rad, hv, gno, cs, inv_rad, &
                            c3, sided, gsx, gsy, gsc, kernel_id, avs, av_alpha, av_beta, ax, ay)
    integer(ip), intent(in) :: n, i, s0, ng, sl, kernel_id
    real(dp), intent(in) :: mlast(group_lanes), sx, sy, xs(n), ys(n)
    real(dp), intent(in) :: us(n), vs(n), vol(n), rad(n), hv(n), gno(n), cs(n), inv_rad(n), c3(n)
    real(dp), intent(in) :: gsx(n), gsy(n), gsc(n)
    logical, intent(in) :: sided
    real(dp), intent(in) :: avs, av_alpha, av_beta
    real(dp), intent(inout) :: ax(group_lanes), ay(group_lanes)
    integer(ip) :: g, k, j, s
    real(dp) :: dx, dy, r2, r, inv_r, fq, dfq, dwi, dwj, f, vdotx, lij, muij, cij, pij, gi, c3i, iri, ri, &
                usi, vsi, csi, hvi, av, rij, xi, yi, hit, mk
    logical :: pair, last
    gi = gno(i)
    c3i = c3(i)
    iri = inv_rad(i)
    ri = rad(i)
    usi = us(i)
    vsi = vs(i)
    csi = cs(i)
    hvi = hv(i)
    xi = xs(i) - sx           ! i's position in the range's image
    yi = ys(i) - sy
    !GCC$ novector
    do g = 1, ng
      last = g == ng
      s = merge(sl, s0 + group_lanes * (g - 1), last)
      ! a group none of whose lanes is closer than max(R_i, R_j) adds only zeros: skipped
      hit = 0.0_dp
      !GCC$ unroll 1
      do k = 1, group_lanes
        j = s + k
        dx = xi - xs(j)
        dy = yi - ys(j)
        rij = max(ri, rad(j))
        mk = merge(mlast(k), 0.0_dp, last)
        hit = max(hit, rij * rij - (dx * dx + dy * dy + mk))
      end do
      if (.not. hit > 0.0_dp) cycle
      !GCC$ unroll 1
      do k = 1, group_lanes        ! vectorised: the lanes side by side (not unrolled before that)
        j = s + k
        dx = xi - xs(j)
        dy = yi - ys(j)
        mk = merge(mlast(k), 0.0_dp, last)
        r2 = dx * dx + dy * dy + mk
        if (sided) r2 = r2 + merge(0.0_dp, block_far * block_far, gsx(j) * xi + gsy(j) * yi >= gsc(j))
        rij = max(ri, rad(j))
        pair = (r2 < rij * rij) .neqv. (r2 <= 0.0_dp)
        r = sqrt(merge(r2, 1.0_dp, pair))           ! off the pairs any positive r: the terms are zeroed
        inv_r = 1.0_dp / r
        call kernel_shape_clamped(kernel_id, r * iri, fq, dfq)
        dwi = c3i * dfq
        call kernel_shape_clamped(kernel_id, r * inv_rad(j), fq, dfq)
        dwj = c3(j) * dfq
        f = 0.5_dp * vol(j) * (gi * dwi + gno(j) * dwj)
        vdotx = (usi - us(j)) * dx + (vsi - vs(j)) * dy
        lij = 0.25_dp * (ri + rad(j))
        muij = lij * vdotx / (r2 + 0.01_dp * lij * lij)
        cij = 0.5_dp * (csi + cs(j))
        pij = (-av_alpha * cij * muij + av_beta * muij * muij) / (0.5_dp * (hvi + hv(j)))
        av = vol(j) * pij * 0.5_dp * (dwi + dwj)
        f = f + merge(av, 0.0_dp, vdotx < avs)
        f = merge(f * inv_r, 0.0_dp, pair)
        ax(k) = ax(k) + f * dx
        ay(k) = ay(k) + f * dy
      end do
    end do
  end subroutine run_force

end module sph2d_momentum
