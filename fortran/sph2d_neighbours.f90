!! sph2d_neighbours: cell-linked list for fixed-radius neighbour search in 2D.
!! Particles are counting-sorted into square-ish cells no smaller than the
!! search radius, so every neighbour of a particle lies in the 3x3 block of
!! cells around it: O(N) build and O(N) query for bounded density.
!! Periodic directions wrap cells and return the image shift (m) to add to
!! the neighbour's coordinate. The grid is a local object owned by the caller:
!! no module state.
module sph2d_neighbours
  use sph2d_kinds, only: dp, ip
  implicit none
  private
  public :: cell_grid, grid_build, grid_block, grid_ranges, max_ranges

  type :: cell_grid
    real(dp) :: x0 = 0.0_dp, y0 = 0.0_dp   !! origin of cell (1,1), m
    real(dp) :: cx = 1.0_dp, cy = 1.0_dp   !! cell sizes, m
    real(dp) :: lx = 0.0_dp, ly = 0.0_dp   !! periodic lengths (0: not periodic), m
    integer(ip) :: ncx = 1, ncy = 1
    integer(ip), allocatable :: start(:)   !! first sorted slot of each cell, size ncx*ncy+1
    integer(ip), allocatable :: order(:)   !! sorted slot -> original particle index
    integer(ip), allocatable :: cell(:)    !! cell id of each sorted slot
  end type cell_grid

  !! at most this many contiguous slot ranges cover a 3x3 block (grid_ranges)
  integer(ip), parameter :: max_ranges = 9

contains

  !! Build the cell list for n points with search radius rmax.
  !! per_lx/per_ly > 0 make x/y periodic on [per_x0, per_x0+per_lx) etc.;
  !! points must already lie in that interval. ierr = 1 if a periodic length
  !! is shorter than 2*rmax (minimum image would be ambiguous).
  subroutine grid_build(n, x, y, rmax, per_x0, per_lx, per_y0, per_ly, grid, ierr)
    integer(ip), intent(in) :: n
    real(dp), intent(in) :: x(n), y(n), rmax, per_x0, per_lx, per_y0, per_ly
    type(cell_grid), intent(out) :: grid
    integer(ip), intent(out) :: ierr
    integer(ip) :: i, c, ix, iy, ncell
    integer(ip), allocatable :: cell_of(:), fill(:)
    real(dp) :: xmax, ymax, grow

    ierr = 0
    if ((per_lx > 0.0_dp .and. per_lx < 2.0_dp * rmax) .or. &
        (per_ly > 0.0_dp .and. per_ly < 2.0_dp * rmax)) then
      ierr = 1
      return
    end if
    grid%lx = max(per_lx, 0.0_dp)
    grid%ly = max(per_ly, 0.0_dp)
    grow = 1.0_dp
    do
      call axis_cells(n, x, rmax * grow, per_x0, grid%lx, grid%x0, grid%cx, grid%ncx, xmax)
      call axis_cells(n, y, rmax * grow, per_y0, grid%ly, grid%y0, grid%cy, grid%ncy, ymax)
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
  end subroutine grid_build

  !! Cells along one axis: origin, size and count.
  pure subroutine axis_cells(n, x, csize, per_x0, per_l, x0, cx, ncx, xmax)
    integer(ip), intent(in) :: n
    real(dp), intent(in) :: x(n), csize, per_x0, per_l
    real(dp), intent(out) :: x0, cx, xmax
    integer(ip), intent(out) :: ncx
    if (per_l > 0.0_dp) then
      x0 = per_x0
      ncx = max(1_ip, int(per_l / csize, ip))
      cx = per_l / real(ncx, dp)
      xmax = per_x0 + per_l
    else
      x0 = minval(x)
      xmax = maxval(x)
      cx = csize
      ncx = int((xmax - x0) / cx, ip) + 1_ip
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
  !! the same order, with 3 inner loops instead of 9 on a non-periodic grid.
  pure subroutine grid_ranges(grid, c, nr, jlo, jhi, sx, sy)
    type(cell_grid), intent(in) :: grid
    integer(ip), intent(in) :: c
    integer(ip), intent(out) :: nr
    integer(ip), intent(out) :: jlo(max_ranges), jhi(max_ranges)
    real(dp), intent(out) :: sx(max_ranges), sy(max_ranges)
    integer(ip) :: nb, b, cells(9), last
    real(dp) :: bsx(9), bsy(9)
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

end module sph2d_neighbours
