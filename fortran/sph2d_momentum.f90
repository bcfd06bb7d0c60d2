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
  use sph2d_neighbours, only: cell_grid, grid_ranges, max_ranges, block_pad, block_copy_min, block_far
  implicit none
  private
  public :: internal_force_sorted

contains

  !! gno = N/Omega and cs = sqrt(max(N, 0) H) per particle (sorted order);
  !! dW/dr = c/R^3 f'(r/R) with 1/R and c/R^3 kept per particle (kernel_shape).
  !! Loops run cell by cell (the block found once per cell); each particle's
  !! sum is taken by one thread in a fixed order: thread-count independent.
  !! In a cell of block_copy_min slots or more, the neighbour data of its block's candidates (every
  !! slot range, and the range's image shift in two more columns) are copied once into
  !! contiguous columns, padded to a multiple of block_pad with candidates far away; per particle one
  !! branch-free loop over all of them (block_force: the kernels clamped, zero off the pairs),
  !! which the compiler vectorises without a remainder, then the sum in candidate order. One
  !! long loop per particle instead of one short loop per slot range (range_force, still run in
  !! the cells with fewer slots, where the copy costs more than it saves): the set-up of a
  !! vector loop (about 130 instructions) and its scalar remainder were half the sweep. Both
  !! paths form every term with the same arithmetic ((x_i - s) - x_j), so which one a cell takes
  !! changes no result.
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
    integer(ip), parameter :: nf = 16      ! columns of the block copy
    integer(ip) :: c, i, b, q, m, mp, mb, nb, nr, jlo(max_ranges), jhi(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges), ax, ay, cnorm
    real(dp), allocatable :: inv_rad(:), c3(:), fx(:), fy(:), blk(:, :)
    logical :: av_on, sided, shifted
    av_on = av_alpha > 0.0_dp .or. av_beta > 0.0_dp
    sided = nreal < n                 ! ghosts present: test which neighbours are seen
    shifted = grid%lx > 0.0_dp .or. grid%ly > 0.0_dp   ! image shifts (else all zero)
    cnorm = kernel_norm(kernel_id)
    allocate(inv_rad(n), c3(n))
    !$omp parallel do if(n >= omp_min_n) schedule(static)
    do i = 1, n
      inv_rad(i) = 1.0_dp / rad(i)
      c3(i) = cnorm * inv_rad(i)**3
    end do
    !$omp end parallel do
    !$omp parallel if(n >= omp_min_n) private(c, i, b, q, m, mp, mb, nb, nr, jlo, jhi, sx, sy, ax, ay, &
    !$omp&   fx, fy, blk)
    mb = 0
    !$omp do schedule(dynamic, 16)
    do c = 1, size(grid%start) - 1
      if (grid%start(c + 1) == grid%start(c)) cycle
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      m = sum(jhi(1:nr) - jlo(1:nr) + 1)
      if (grid%start(c + 1) - grid%start(c) < block_copy_min) then
        ! few particles share this block: the copy would cost more than it saves
        if (m > mb) then
          if (mb > 0) deallocate(fx, fy, blk)
          mb = max(2 * m, 64)
          allocate(fx(mb), fy(mb), blk(mb, nf))
          blk(:, 15:16) = 0.0_dp             ! the image shifts: zero for good on an open grid
        end if
        do i = grid%start(c), grid%start(c + 1) - 1
          if (grid%order(i) > nreal) then
            tx(i) = 0.0_dp
            ty(i) = 0.0_dp
            cycle
          end if
          q = 0
          do b = 1, nr
            if (kernel_id == kernel_wendland) then
              call range_force(n, i, jlo(b), jhi(b), xs(i) - sx(b), ys(i) - sy(b), xs, ys, us, vs, vol, rad, hv, &
                               gno, cs, inv_rad, c3, sided, gsx, gsy, gsc, kernel_wendland, av_on, av_alpha, &
                               av_beta, fx(q + 1:), fy(q + 1:))
            else
              call range_force(n, i, jlo(b), jhi(b), xs(i) - sx(b), ys(i) - sy(b), xs, ys, us, vs, vol, rad, hv, &
                               gno, cs, inv_rad, c3, sided, gsx, gsy, gsc, kernel_cubic, av_on, av_alpha, &
                               av_beta, fx(q + 1:), fy(q + 1:))
            end if
            q = q + jhi(b) - jlo(b) + 1
          end do
          ax = 0.0_dp
          ay = 0.0_dp
          do q = 1, m
            ax = ax + fx(q)
            ay = ay + fy(q)
          end do
          tx(i) = ax
          ty(i) = ay
        end do
        cycle
      end if
      mp = ((m + block_pad - 1) / block_pad) * block_pad
      if (mp > mb) then
        if (mb > 0) deallocate(fx, fy, blk)
        mb = max(2 * mp, 64)
        allocate(fx(mb), fy(mb), blk(mb, nf))
        blk(:, 15:16) = 0.0_dp             ! the image shifts: zero for good on an open grid
      end if
      ! the block's candidates, contiguous, shifted into i's image
      q = 0
      do b = 1, nr
        nb = jhi(b) - jlo(b) + 1
        blk(q + 1:q + nb, 1) = xs(jlo(b):jhi(b))
        blk(q + 1:q + nb, 2) = ys(jlo(b):jhi(b))
        if (shifted) then
          blk(q + 1:q + nb, 15) = sx(b)
          blk(q + 1:q + nb, 16) = sy(b)
        end if
        blk(q + 1:q + nb, 3) = us(jlo(b):jhi(b))
        blk(q + 1:q + nb, 4) = vs(jlo(b):jhi(b))
        blk(q + 1:q + nb, 5) = vol(jlo(b):jhi(b))
        blk(q + 1:q + nb, 6) = rad(jlo(b):jhi(b))
        blk(q + 1:q + nb, 7) = hv(jlo(b):jhi(b))
        blk(q + 1:q + nb, 8) = gno(jlo(b):jhi(b))
        blk(q + 1:q + nb, 9) = cs(jlo(b):jhi(b))
        blk(q + 1:q + nb, 10) = inv_rad(jlo(b):jhi(b))
        blk(q + 1:q + nb, 11) = c3(jlo(b):jhi(b))
        if (sided) then
          blk(q + 1:q + nb, 12) = gsx(jlo(b):jhi(b))
          blk(q + 1:q + nb, 13) = gsy(jlo(b):jhi(b))
          blk(q + 1:q + nb, 14) = gsc(jlo(b):jhi(b))
        end if
        q = q + nb
      end do
      ! padding: far away (no pair), every value finite and the depths positive
      blk(m + 1:mp, 1) = block_far
      blk(m + 1:mp, 2:5) = 0.0_dp
      blk(m + 1:mp, 6:7) = 1.0_dp
      blk(m + 1:mp, 8:9) = 0.0_dp
      blk(m + 1:mp, 10) = 1.0_dp
      blk(m + 1:mp, 11:13) = 0.0_dp
      blk(m + 1:mp, 14) = -1.0_dp
      if (shifted) blk(m + 1:mp, 15:16) = 0.0_dp
      do i = grid%start(c), grid%start(c + 1) - 1
        if (grid%order(i) > nreal) then
          tx(i) = 0.0_dp
          ty(i) = 0.0_dp
          cycle
        end if
        if (kernel_id == kernel_wendland) then
          call block_force(mp, xs(i), ys(i), us(i), vs(i), rad(i), hv(i), gno(i), cs(i), inv_rad(i), c3(i), &
                           blk(1:mp, 1), blk(1:mp, 2), blk(1:mp, 3), blk(1:mp, 4), blk(1:mp, 5), blk(1:mp, 6), &
                           blk(1:mp, 7), blk(1:mp, 8), blk(1:mp, 9), blk(1:mp, 10), blk(1:mp, 11), &
                           blk(1:mp, 15), blk(1:mp, 16), kernel_wendland, av_on, av_alpha, av_beta, fx, fy)
        else
          call block_force(mp, xs(i), ys(i), us(i), vs(i), rad(i), hv(i), gno(i), cs(i), inv_rad(i), c3(i), &
                           blk(1:mp, 1), blk(1:mp, 2), blk(1:mp, 3), blk(1:mp, 4), blk(1:mp, 5), blk(1:mp, 6), &
                           blk(1:mp, 7), blk(1:mp, 8), blk(1:mp, 9), blk(1:mp, 10), blk(1:mp, 11), &
                           blk(1:mp, 15), blk(1:mp, 16), kernel_cubic, av_on, av_alpha, av_beta, fx, fy)
        end if
        ! ghosts not seen from i act as no pair (a separate loop: the one above stays as without walls)
        if (sided) then
          do q = 1, mp
            if (blk(q, 12) * (xs(i) - blk(q, 15)) + blk(q, 13) * (ys(i) - blk(q, 16)) < blk(q, 14)) then
              fx(q) = 0.0_dp
              fy(q) = 0.0_dp
            end if
          end do
        end if
        ax = 0.0_dp
        ay = 0.0_dp
        do q = 1, m
          ax = ax + fx(q)
          ay = ay + fy(q)
        end do
        tx(i) = ax
        ty(i) = ay
      end do
    end do
    !$omp end do
    if (mb > 0) deallocate(fx, fy, blk)
    !$omp end parallel
  end subroutine internal_force_sorted

  !! The force terms (fx, fy)(q) on particle i (position xi, yi; its values ui ... c3i) from
  !! the candidates q = 1..mp of its cell's block (columns bx ... bc3: position in i's image,
  !! velocity, volume, radius, depth, N/Omega, wave speed, 1/R, c/R^3), zero where
  !! r >= max(R_i, R_j) or r = 0: pressure and, on approaching pairs, artificial viscosity.
  !! Branch-free over contiguous columns, mp a multiple of block_pad: the loop vectorises with plain
  !! loads and no remainder.
  pure subroutine block_force(mp, xi, yi, usi, vsi, ri, hvi, gi, csi, iri, c3i, bx, by, bu, bv, bvol, brad, bh, &
                              bg, bcs, bir, bc3, bsx, bsy, kernel_id, av_on, av_alpha, av_beta, fx, fy)
    integer(ip), intent(in) :: mp, kernel_id
    real(dp), intent(in) :: xi, yi, usi, vsi, ri, hvi, gi, csi, iri, c3i
    real(dp), intent(in) :: bx(mp), by(mp), bu(mp), bv(mp), bvol(mp), brad(mp), bh(mp), bg(mp), bcs(mp), &
                            bir(mp), bc3(mp), bsx(mp), bsy(mp)
    logical, intent(in) :: av_on
    real(dp), intent(in) :: av_alpha, av_beta
    real(dp), intent(inout) :: fx(mp), fy(mp)
    integer(ip) :: q
    real(dp) :: dx, dy, r2, r, inv_r, fq, dfq, dwi, dwj, f, vdotx, lij, muij, cij, pij, avs, av, rij
    logical :: pair
    avs = merge(0.0_dp, -huge(1.0_dp), av_on)     ! no viscosity: no vdotx is below -huge
    !GCC$ unroll 1
    do q = 1, mp
      dx = (xi - bsx(q)) - bx(q)        ! i's position in the candidate's image, as range_force
      dy = (yi - bsy(q)) - by(q)
      r2 = dx * dx + dy * dy
      rij = max(ri, brad(q))
      pair = (r2 < rij * rij) .neqv. (r2 <= 0.0_dp)
      r = sqrt(merge(r2, 1.0_dp, pair))           ! off the pairs any positive r: the terms are zeroed
      inv_r = 1.0_dp / r
      call kernel_shape_clamped(kernel_id, r * iri, fq, dfq)
      dwi = c3i * dfq
      call kernel_shape_clamped(kernel_id, r * bir(q), fq, dfq)
      dwj = bc3(q) * dfq
      f = 0.5_dp * bvol(q) * (gi * dwi + bg(q) * dwj)
      vdotx = (usi - bu(q)) * dx + (vsi - bv(q)) * dy
      lij = 0.25_dp * (ri + brad(q))
      muij = lij * vdotx / (r2 + 0.01_dp * lij * lij)
      cij = 0.5_dp * (csi + bcs(q))
      pij = (-av_alpha * cij * muij + av_beta * muij * muij) / (0.5_dp * (hvi + bh(q)))
      av = bvol(q) * pij * 0.5_dp * (dwi + dwj)
      f = f + merge(av, 0.0_dp, vdotx < avs)
      f = merge(f * inv_r, 0.0_dp, pair)
      fx(q) = f * dx
      fy(q) = f * dy
    end do
  end subroutine block_force

  !! The force terms (fx, fy)(q) of particle i from the candidates jlo..jhi of one slot range
  !! (xi, yi: its position minus the range's image shift), zero where r >= max(R_i, R_j),
  !! r = 0 or (sided) j is not seen from i (a ghost from behind its wall): pressure and, on approaching
  !! pairs, artificial viscosity. Branch-free over contiguous slots, so the loop vectorises
  !! with plain (not gathered) loads.
  pure subroutine range_force(n, i, jlo, jhi, xi, yi, xs, ys, us, vs, vol, rad, hv, gno, cs, inv_rad, c3, &
                              sided, gsx, gsy, gsc, kernel_id, av_on, av_alpha, av_beta, fx, fy)
    integer(ip), intent(in) :: n, i, jlo, jhi, kernel_id
    real(dp), intent(in) :: xi, yi, xs(n), ys(n)
    real(dp), intent(in) :: us(n), vs(n), vol(n), rad(n), hv(n), gno(n), cs(n), inv_rad(n), c3(n)
    real(dp), intent(in) :: gsx(n), gsy(n), gsc(n)
    logical, intent(in) :: sided
    logical, intent(in) :: av_on
    real(dp), intent(in) :: av_alpha, av_beta
    real(dp), intent(inout) :: fx(jhi - jlo + 1), fy(jhi - jlo + 1)
    integer(ip) :: j
    real(dp) :: dx, dy, r2, r, inv_r, fq, dfq, dwi, dwj, f, vdotx, lij, muij, cij, pij, gi, c3i, iri, ri, &
                usi, vsi, csi, hvi, avs, av, rij
    logical :: pair
    gi = gno(i)
    c3i = c3(i)
    iri = inv_rad(i)
    ri = rad(i)
    usi = us(i)
    vsi = vs(i)
    csi = cs(i)
    hvi = hv(i)
    avs = merge(0.0_dp, -huge(1.0_dp), av_on)     ! no viscosity: no vdotx is below -huge
    ! ranges are short (a row of 3 cells, about 12 slots at k = 2): unrolling the SIMD loop would
    ! leave them all to the scalar remainder
    !GCC$ unroll 1
    do j = jlo, jhi
      dx = xi - xs(j)
      dy = yi - ys(j)
      r2 = dx * dx + dy * dy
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
      fx(j - jlo + 1) = f * dx
      fy(j - jlo + 1) = f * dy
    end do
    ! ghosts not seen from i act as no pair (a separate loop: the one above stays as without walls)
    if (sided) then
      do j = jlo, jhi
        if (gsx(j) * xi + gsy(j) * yi < gsc(j)) then
          fx(j - jlo + 1) = 0.0_dp
          fy(j - jlo + 1) = 0.0_dp
        end if
      end do
    end if
  end subroutine range_force

end module sph2d_momentum
