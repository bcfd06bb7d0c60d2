!! sph2d_neighbours: cell-linked list for fixed-radius neighbour search in 2D.
!! Particles are counting-sorted into square-ish cells no smaller than the
!! search radius, so every neighbour of a particle lies in the 3x3 block of
!! cells around it: O(N) build and O(N) query for bounded density.
!! Periodic directions wrap cells and return the image shift (m) to add to
!! the neighbour's coordinate. The grid is a local object owned by the caller:
!! no module state.
!! Variable radii (grid_build with rad): on a non-periodic grid the cells may be
!! smaller than the largest radius (down to 1/max_reach of it) and each cell c
!! carries its own reach(c), the number of cell rings to search: enough for any
!! pair closer than max(R_i, R_j) (R_j of any particle within max_reach cells),
!! so a few particles with a large radius no longer enlarge every search.
!! grid_refit keeps the cells and the sort of a built grid for new radii (the
!! variable smoothing length updated within a step) when its cells still cover them.
module sph2d_neighbours
  use sph2d_kinds, only: dp, ip
  implicit none
  private
  public :: cell_grid, grid_build, grid_refit, grid_block, grid_ranges, grid_cover, max_ranges, neighbour_count
  public :: block_pad, block_far, block_worth, block_copy, lane_join
  public :: group_lanes, group_join, cell_has_real, grid_open, row_window, window_min

  type :: cell_grid
    real(dp) :: x0 = 0.0_dp, y0 = 0.0_dp   !! origin of cell (1,1), m
    real(dp) :: cx = 1.0_dp, cy = 1.0_dp   !! cell sizes, m
    real(dp) :: lx = 0.0_dp, ly = 0.0_dp   !! periodic lengths (0: not periodic), m
    integer(ip) :: ncx = 1, ncy = 1
    integer(ip), allocatable :: start(:)   !! first sorted slot of each cell, size ncx*ncy+1
    integer(ip), allocatable :: order(:)   !! sorted slot -> original particle index
    integer(ip), allocatable :: cell(:)    !! cell id of each sorted slot
    integer(ip), allocatable :: reach(:)   !! rings of cells to search around each cell (1: 3x3 block)
    real(dp), allocatable :: rcell(:)      !! largest radius in each cell (open grids with radii: set_reach)
  end type cell_grid

  !! at most this many contiguous slot ranges cover a 3x3 block (grid_ranges)
  integer(ip), parameter :: max_ranges = 9
  !! largest reach in cells (cells are at least rmax / max_reach); 2*max_reach+1 <= max_ranges
  integer(ip), parameter :: max_reach = 4

  !! Block copies (the depth sweep of sph2d_depth): in a cell where it pays (block_worth), a
  !! column of the block's
  !! candidates is copied once into contiguous storage (block_copy, the image shift added to
  !! coordinates), padded to a multiple of block_pad (8 doubles: an AVX-512 vector) with candidates
  !! at block_far (r^2 = 1e200 from any particle: beyond every radius, finite), so that each
  !! particle of the cell runs one branch-free loop over all of them without a remainder.
  integer(ip), parameter :: block_pad = 8
  integer(ip), parameter :: block_copy_min = 5
  real(dp), parameter :: block_far = 1.0e100_dp

  !! Candidate groups (the force sweep of sph2d_momentum): a block's slot ranges are read in place,
  !! group_lanes consecutive slots at a time (one AVX2 register of doubles), each lane masked to its
  !! range (sph2d_momentum run_force), so that a branch-free loop over the groups needs no copy and no
  !! remainder.
  integer(ip), parameter :: group_lanes = 4

  !! On open grids, the pair sweeps read a block of at least this many slots per particle over the runs
  !! of its rows within reach (row_window): at k = 4.5 blocks hold 250-450 slots for about 60 pairs and
  !! the runs about half of them; in the blocks of k = 2-3 (20-60 slots) the runs cost more than they save.
  integer(ip), parameter :: window_min = 96

contains

  !! Build the cell list for n points with search radius rmax.
  !! per_lx/per_ly > 0 make x/y periodic on [per_x0, per_x0+per_lx) etc.;
  !! points must already lie in that interval. ierr = 1 if a periodic length
  !! is shorter than 2*rmax (minimum image would be ambiguous).
  !! rad (optional, the particles' radii, max = rmax): size the cells by the
  !! mean radius (no smaller than rmax/max_reach) and set a reach per cell;
  !! without it, or on a periodic grid, cells are rmax wide and reach = 1.
  subroutine grid_build(n, x, y, rmax, per_x0, per_lx, per_y0, per_ly, grid, ierr, rad)
    integer(ip), intent(in) :: n
    real(dp), intent(in) :: x(n), y(n), rmax, per_x0, per_lx, per_y0, per_ly
    type(cell_grid), intent(out) :: grid
    integer(ip), intent(out) :: ierr
    real(dp), intent(in), optional :: rad(n)
    integer(ip) :: i, c, ix, iy, ncell
    integer(ip), allocatable :: cell_of(:), fill(:)
    real(dp) :: xmax, ymax, grow, csize
    logical :: varied

    ierr = 0
    if ((per_lx > 0.0_dp .and. per_lx < 2.0_dp * rmax) .or. &
        (per_ly > 0.0_dp .and. per_ly < 2.0_dp * rmax)) then
      ierr = 1
      return
    end if
    grid%lx = max(per_lx, 0.0_dp)
    grid%ly = max(per_ly, 0.0_dp)
    varied = .false.
    if (present(rad)) varied = grid%lx <= 0.0_dp .and. grid%ly <= 0.0_dp .and. n > 0
    csize = rmax
    if (varied) csize = min(rmax, max(sum(rad) / real(n, dp), rmax / real(max_reach, dp)))
    ! a zero radius finds no pair at any cell size; cells of zero width would never grow below
    if (.not. csize > 0.0_dp) csize = 1.0_dp
    grow = 1.0_dp
    do
      call axis_cells(n, x, csize * grow, per_x0, grid%lx, grid%x0, grid%cx, grid%ncx, xmax)
      call axis_cells(n, y, csize * grow, per_y0, grid%ly, grid%y0, grid%cy, grid%ncy, ymax)
      ! cap the cell count for sparse, wide point sets (cells may only grow)
      if (real(grid%ncx, dp) * real(grid%ncy, dp) <= 4.0_dp * real(n, dp) + 64.0_dp) exit
      grow = grow * 1.5_dp
    end do
    ncell = grid%ncx * grid%ncy

    allocate(cell_of(n), grid%start(ncell + 1), grid%order(n), grid%cell(n), fill(ncell))
    grid%start = 0
    do i = 1, n
      ix = min(max(int((x(i) - grid%x0) / grid%cx) + 1, 1), grid%ncx)
      iy = min(max(int((y(i) - grid%y0) / grid%cy) + 1, 1), grid%ncy)
      c = ix + (iy - 1) * grid%ncx
      cell_of(i) = c
      grid%start(c + 1) = grid%start(c + 1) + 1
    end do
    grid%start(1) = 1
    do c = 1, ncell
      grid%start(c + 1) = grid%start(c + 1) + grid%start(c)
    end do
    fill = 0
    do i = 1, n
      c = cell_of(i)
      grid%order(grid%start(c) + fill(c)) = i
      grid%cell(grid%start(c) + fill(c)) = c
      fill(c) = fill(c) + 1
    end do
    allocate(grid%reach(ncell))
    grid%reach = 1
    if (varied) call set_reach(grid, rad, rmax)
  end subroutine grid_build

  !! New radii rad (original particle order, max = rmax) on a built grid, same
  !! points: fits = .true. and the reach of every cell reset for rad (open grid)
  !! when the cells cover rmax (at least rmax wide on a grid with a periodic axis,
  !! whose search is the 3x3 block, and whose periodic lengths must be >= 2 rmax;
  !! at least rmax/max_reach wide on an open grid); else fits = .false. and the
  !! grid is unchanged (the caller rebuilds it with grid_build).
  subroutine grid_refit(grid, rad, rmax, fits)
    type(cell_grid), intent(inout) :: grid
    real(dp), intent(in) :: rad(:), rmax
    logical, intent(out) :: fits
    real(dp) :: cell
    cell = min(grid%cx, grid%cy)
    if (grid%lx > 0.0_dp .or. grid%ly > 0.0_dp) then
      fits = rmax <= cell
      if (grid%lx > 0.0_dp) fits = fits .and. grid%lx >= 2.0_dp * rmax
      if (grid%ly > 0.0_dp) fits = fits .and. grid%ly >= 2.0_dp * rmax
    else
      fits = rmax <= real(max_reach, dp) * cell
      if (fits .and. size(grid%order) > 0) call set_reach(grid, rad, rmax)
    end if
  end subroutine grid_refit

  !! Every point closer than grid_cover(grid, c) to a point of cell c lies in
  !! the block of grid_ranges(grid, c): the cell size on a grid with a periodic
  !! axis (3x3 block), reach(c) cells on an open one.
  pure function grid_cover(grid, c) result(cover)
    type(cell_grid), intent(in) :: grid
    integer(ip), intent(in) :: c
    real(dp) :: cover
    cover = min(grid%cx, grid%cy)
    if (grid%lx <= 0.0_dp .and. grid%ly <= 0.0_dp) cover = real(grid%reach(c), dp) * cover
  end function grid_cover

  !! reach(c) = ceiling(M(c)/cell), M(c) the largest radius within max_reach
  !! cells of c (a max filter of the per-cell largest radius, x then y), at
  !! least 1. A pair (i in c, j) with r < max(R_i, R_j) is at most
  !! ceiling(max(R_i, R_j)/cell) <= reach(c) cells apart along each axis.
  subroutine set_reach(grid, rad, rmax)
    type(cell_grid), intent(inout) :: grid
    real(dp), intent(in) :: rad(:), rmax
    real(dp), allocatable :: cmax(:), tmp(:)
    integer(ip) :: i, c, iy, lo, hi, d, kmax, nxc, nyc
    real(dp) :: cell
    nxc = grid%ncx
    nyc = grid%ncy
    cell = min(grid%cx, grid%cy)
    kmax = min(max_reach, max(1_ip, int(ceiling(rmax / cell), ip)))
    allocate(cmax(nxc * nyc), tmp(nxc * nyc))
    cmax = 0.0_dp
    do i = 1, size(grid%order)
      c = grid%cell(i)
      cmax(c) = max(cmax(c), rad(grid%order(i)))
    end do
    grid%rcell = cmax
    ! the max filter as shifted whole-row (x) and whole-grid (y) maxima: the same maxima as a
    ! window per cell, in loops over contiguous cells that vectorise
    tmp = cmax
    do d = 1, min(kmax, nxc - 1)
      do iy = 1, nyc
        lo = (iy - 1) * nxc
        tmp(lo + 1 + d:lo + nxc) = max(tmp(lo + 1 + d:lo + nxc), cmax(lo + 1:lo + nxc - d))
        tmp(lo + 1:lo + nxc - d) = max(tmp(lo + 1:lo + nxc - d), cmax(lo + 1 + d:lo + nxc))
      end do
    end do
    cmax = tmp
    do d = 1, min(kmax, nyc - 1)
      hi = (nyc - d) * nxc
      cmax(1 + d * nxc:nxc * nyc) = max(cmax(1 + d * nxc:nxc * nyc), tmp(1:hi))
      cmax(1:hi) = max(cmax(1:hi), tmp(1 + d * nxc:nxc * nyc))
    end do
    do c = 1, nxc * nyc
      grid%reach(c) = min(kmax, max(1_ip, int(ceiling(cmax(c) / cell), ip)))
    end do
  end subroutine set_reach

  !! Cells along one axis: origin, size and count.
  pure subroutine axis_cells(n, x, csize, per_x0, per_l, x0, cx, ncx, xmax)
    integer(ip), intent(in) :: n
    real(dp), intent(in) :: x(n), csize, per_x0, per_l
    real(dp), intent(out) :: x0, cx, xmax
    integer(ip), intent(out) :: ncx
    ! counts of cells above this are taken as this (the caller's cap then grows the cells): a span of more
    ! than huge(ip) cells must not wrap the integer count negative
    real(dp), parameter :: max_cells = 2.0_dp**30
    real(dp) :: cells
    if (per_l > 0.0_dp) then
      x0 = per_x0
      cells = per_l / csize
      if (.not. cells < max_cells) cells = max_cells
      ncx = max(1_ip, int(cells, ip))
      cx = per_l / real(ncx, dp)
      xmax = per_x0 + per_l
    else
      x0 = minval(x)
      xmax = maxval(x)
      cx = csize
      cells = (xmax - x0) / cx
      if (.not. cells < max_cells) cells = max_cells
      ncx = int(cells, ip) + 1_ip
    end if
  end subroutine axis_cells

  !! The cells of the 3x3 block around cell c, with the image shift
  !! (sx, sy) to add to a neighbour's coordinates in each (periodic wrap).
  pure subroutine grid_block(grid, c, nb, cells, sx, sy)
    type(cell_grid), intent(in) :: grid
    integer(ip), intent(in) :: c
    integer(ip), intent(out) :: nb
    integer(ip), intent(out) :: cells(9)
    real(dp), intent(out) :: sx(9), sy(9)
    integer(ip) :: ix, iy, dx, dy, jx, jy, lox, hix, loy, hiy
    real(dp) :: shx, shy
    ix = mod(c - 1, grid%ncx) + 1
    iy = (c - 1) / grid%ncx + 1
    ! A cell may appear twice with different image shifts when a periodic
    ! axis has fewer than three cells; since the periodic length is at least
    ! 2*rmax, a pair lies within rmax through at most one image.
    lox = -1; hix = 1; loy = -1; hiy = 1
    nb = 0
    do dy = loy, hiy
      jy = iy + dy
      shy = 0.0_dp
      if (grid%ly > 0.0_dp) then
        if (jy < 1) then
          jy = jy + grid%ncy
          shy = -grid%ly
        else if (jy > grid%ncy) then
          jy = jy - grid%ncy
          shy = grid%ly
        end if
      else if (jy < 1 .or. jy > grid%ncy) then
        cycle
      end if
      do dx = lox, hix
        jx = ix + dx
        shx = 0.0_dp
        if (grid%lx > 0.0_dp) then
          if (jx < 1) then
            jx = jx + grid%ncx
            shx = -grid%lx
          else if (jx > grid%ncx) then
            jx = jx - grid%ncx
            shx = grid%lx
          end if
        else if (jx < 1 .or. jx > grid%ncx) then
          cycle
        end if
        nb = nb + 1
        cells(nb) = jx + (jy - 1) * grid%ncx
        sx(nb) = shx
        sy(nb) = shy
      end do
    end do
  end subroutine grid_block

  !! The 3x3 block around cell c as contiguous ranges of sorted slots
  !! jlo(r)..jhi(r), each with its image shift (sx, sy): cells are numbered
  !! row by row and particles sorted by cell, so the (up to) three cells of a
  !! block row that share a shift are one range. Same pairs as grid_block, in
  !! the same order. On a non-periodic grid the block has reach(c) rings of
  !! cells (2 reach(c) + 1 rows, one range each).
  pure subroutine grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
    type(cell_grid), intent(in) :: grid
    integer(ip), intent(in) :: c
    integer(ip), intent(out) :: nr
    integer(ip), intent(out) :: jlo(max_ranges), jhi(max_ranges)
    real(dp), intent(out) :: sx(max_ranges), sy(max_ranges)
    integer(ip) :: nb, b, cells(9), last, ix, iy, jy, m
    real(dp) :: bsx(9), bsy(9)
    if (grid%lx <= 0.0_dp .and. grid%ly <= 0.0_dp) then
      ! non-periodic: one range per row of the (2m+1)^2 block, clipped to the grid
      m = grid%reach(c)
      ix = mod(c - 1, grid%ncx) + 1
      iy = (c - 1) / grid%ncx + 1
      nr = 0
      do jy = max(1_ip, iy - m), min(grid%ncy, iy + m)
        nr = nr + 1
        jlo(nr) = grid%start(max(1_ip, ix - m) + (jy - 1) * grid%ncx)
        jhi(nr) = grid%start(min(grid%ncx, ix + m) + (jy - 1) * grid%ncx + 1) - 1
        sx(nr) = 0.0_dp
        sy(nr) = 0.0_dp
      end do
      return
    end if
    call grid_block(grid, c, nb, cells, bsx, bsy)
    nr = 0
    last = -1
    do b = 1, nb
      if (nr > 0) then
        if (cells(b) == last + 1 .and. bsx(b) == sx(nr) .and. bsy(b) == sy(nr)) then
          jhi(nr) = grid%start(cells(b) + 1) - 1
          last = cells(b)
          cycle
        end if
      end if
      nr = nr + 1
      jlo(nr) = grid%start(cells(b))
      jhi(nr) = grid%start(cells(b) + 1) - 1
      sx(nr) = bsx(b)
      sy(nr) = bsy(b)
      last = cells(b)
    end do
  end subroutine grid_ranges

  !! Whether the grid has no periodic axis (its blocks are reach(c) rings of cells, one slot range per row).
  pure logical function grid_open(grid)
    type(cell_grid), intent(in) :: grid
    grid_open = grid%lx <= 0.0_dp .and. grid%ly <= 0.0_dp
  end function grid_open

  !! On an open grid: the slots lo..hi of row b of cell c's block (grid_ranges' range b) whose cells
  !! can hold a point closer than rn to (xi, yi): a contiguous run of the row's cells, those whose box
  !! lies within rn (with a relative slack of 1e-9 against round-off; the grid's outermost rows and
  !! columns count as reaching to infinity, so the points clamped into them are covered). Any point
  !! of the row outside lo..hi is at least rn from (xi, yi). lo > hi: none. At k = 4.5 a block holds
  !! about 7 times the pairs; the rows' runs about 3 times (docs/speed.md, sixth round).
  pure subroutine row_window(grid, c, b, xi, yi, rn, lo, hi)
    type(cell_grid), intent(in) :: grid
    integer(ip), intent(in) :: c, b
    real(dp), intent(in) :: xi, yi, rn
    integer(ip), intent(out) :: lo, hi
    real(dp), parameter :: slack = 1.0e-9_dp
    integer(ip) :: ix, iy, jy, m, ja, jb
    real(dp) :: ylo, dy, r, w2, w, qa, qb
    m = grid%reach(c)
    ix = mod(c - 1, grid%ncx) + 1
    iy = (c - 1) / grid%ncx + 1
    jy = max(1_ip, iy - m) + b - 1
    lo = 1
    hi = 0
    r = rn * (1.0_dp + slack)
    ylo = grid%y0 + real(jy - 1, dp) * grid%cy
    dy = 0.0_dp
    if (jy > 1 .and. yi < ylo) dy = ylo - yi
    if (jy < grid%ncy .and. yi > ylo + grid%cy) dy = yi - (ylo + grid%cy)
    w2 = r * r - dy * dy
    if (.not. w2 > 0.0_dp) return
    w = sqrt(w2) * (1.0_dp + slack)
    ! cell columns of xi - w and xi + w, kept within the grid (the outer columns reach to infinity)
    qa = min(max((xi - w - grid%x0) / grid%cx, 0.0_dp), real(grid%ncx - 1, dp))
    qb = min(max((xi + w - grid%x0) / grid%cx, 0.0_dp), real(grid%ncx - 1, dp))
    ja = max(int(qa, ip) + 1, ix - m, 1_ip)
    jb = min(int(qb, ip) + 1, ix + m, grid%ncx)
    if (ja > jb) return
    lo = grid%start(ja + (jy - 1) * grid%ncx)
    hi = grid%start(jb + (jy - 1) * grid%ncx + 1) - 1
  end subroutine row_window

  !! The slots of the nr ranges jlo..jhi of a, one after the other, each range's plus its shift
  !! s(b) (the image shift of grid_ranges for a coordinate, zeros for any other column):
  !! out(1:m), m = the slots' count.
  pure subroutine block_copy(n, nr, jlo, jhi, a, s, m, out)
    integer(ip), intent(in) :: n, nr, jlo(nr), jhi(nr), m
    real(dp), intent(in) :: a(n), s(nr)
    real(dp), intent(inout) :: out(m)
    integer(ip) :: b, q
    q = 0
    do b = 1, nr
      if (s(b) == 0.0_dp) then
        out(q + 1:q + jhi(b) - jlo(b) + 1) = a(jlo(b):jhi(b))
      else
        out(q + 1:q + jhi(b) - jlo(b) + 1) = a(jlo(b):jhi(b)) + s(b)
      end if
      q = q + jhi(b) - jlo(b) + 1
    end do
  end subroutine block_copy

  !! Whether a cell of `slots` slots whose block has nr slot ranges takes the block copy: with
  !! block_copy_min slots or more, or at least one slot per range (each column's copy costs about
  !! as much per range as a particle's loop set-up over it: on periodic grids, 3 ranges and about
  !! 4 slots at k = 2; open grids have small cells of 1-2 slots and 5-9 ranges, where the copy
  !! costs more than it saves: measured, callgrind, docs/speed.md 2026-12-16 fourth round).
  pure logical function block_worth(slots, nr)
    integer(ip), intent(in) :: slots, nr
    block_worth = slots >= block_copy_min .or. slots >= nr
  end function block_worth

  !! Partial sums of block_pad lanes (the pair sweeps sum candidate q of a block copy into lane
  !! mod(q - 1, block_pad) + 1, side by side in SIMD registers) joined in a fixed order.
  pure real(dp) function lane_join(a)
    real(dp), intent(in) :: a(block_pad)
    lane_join = ((a(1) + a(5)) + (a(2) + a(6))) + ((a(3) + a(7)) + (a(4) + a(8)))
  end function lane_join

  !! Whether cell c holds a slot of a real particle (grid%order <= nreal; the others are ghosts, which
  !! the pair sweeps only read as neighbours): a cell of ghosts alone needs no block of its own.
  pure logical function cell_has_real(grid, c, nreal)
    type(cell_grid), intent(in) :: grid
    integer(ip), intent(in) :: c, nreal
    integer(ip) :: i
    cell_has_real = .false.
    do i = grid%start(c), grid%start(c + 1) - 1
      if (grid%order(i) <= nreal) then
        cell_has_real = .true.
        return
      end if
    end do
  end function cell_has_real

  !! The group_lanes partial sums of a group sweep joined in a fixed order.
  pure real(dp) function group_join(a)
    real(dp), intent(in) :: a(group_lanes)
    group_join = (a(1) + a(3)) + (a(2) + a(4))
  end function group_join

  !! Number of neighbours (self included) closer than radius of each of n points, by the cell
  !! list (periodic as grid_build; ierr as grid_build's, counts 0 then).
  subroutine neighbour_count(n, x, y, radius, per_x0, per_lx, per_y0, per_ly, counts, ierr)
    !! cell by cell (the block's slot ranges found once per cell), over positions sorted by cell
    integer(ip), intent(in) :: n
    real(dp), intent(in) :: x(n), y(n), radius, per_x0, per_lx, per_y0, per_ly
    integer(ip), intent(out) :: counts(n), ierr
    type(cell_grid) :: grid
    integer(ip) :: c, i, j, b, nr, cnt, jlo(max_ranges), jhi(max_ranges)
    real(dp) :: sx(max_ranges), sy(max_ranges), dx, dy
    real(dp), allocatable :: xs(:), ys(:)
    counts = 0
    call grid_build(n, x, y, radius, per_x0, per_lx, per_y0, per_ly, grid, ierr)
    if (ierr /= 0) return
    allocate(xs(n), ys(n))
    xs = x(grid%order)
    ys = y(grid%order)
    do c = 1, size(grid%start) - 1
      if (grid%start(c + 1) == grid%start(c)) cycle
      call grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
      do i = grid%start(c), grid%start(c + 1) - 1
        cnt = 0
        do b = 1, nr
          do j = jlo(b), jhi(b)
            dx = xs(i) - (xs(j) + sx(b))
            dy = ys(i) - (ys(j) + sy(b))
            cnt = cnt + merge(1_ip, 0_ip, dx * dx + dy * dy < radius * radius)
          end do
        end do
        counts(grid%order(i)) = cnt
      end do
    end do
  end subroutine neighbour_count

end module sph2d_neighbours
