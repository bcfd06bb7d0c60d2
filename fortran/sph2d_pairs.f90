!! sph2d_pairs: the step's pair list, one neighbour search shared by the sweeps.
!! The first depth sweep of a step (sph2d_depth radius_depth_omega_sorted) tests every
!! candidate of a cell's block once; the candidates it finds close enough are written here, so
!! the force sweep (sph2d_momentum internal_force_listed) runs over those pairs only instead of
!! testing the whole block again.
!! A pair is stored as one integer, code = 16 j + b: the neighbour's sorted slot j and the slot
!! range b of the block it came from (its periodic image shift, sph2d_neighbours grid_ranges;
!! max_ranges < 16). The pairs of slot i are pool(owner(i))%code(first(i) : first(i) + count(i) - 1)
!! in the order of the block (the summation order of the sweeps). One pool per OpenMP thread:
!! each thread appends the pairs of the cells it sweeps to its own pool (no lock); which pool holds
!! a particle's pairs depends on the schedule, the pairs and their order do not.
!! The list is a local object of the step: no module state.
module sph2d_pairs
  use sph2d_kinds, only: ip
  implicit none
  private
  public :: pair_pool, pair_list, pairs_init, pool_reserve, pair_code, pair_slot, pair_range

  integer(ip), parameter :: range_bits = 4

  type :: pair_pool
    integer(ip), allocatable :: code(:)
    integer(ip) :: used = 0
  end type pair_pool

  type :: pair_list
    type(pair_pool), allocatable :: pool(:)   !! one per thread, pool(0:nthreads-1)
    integer(ip), allocatable :: owner(:)      !! per sorted slot: the pool holding its pairs
    integer(ip), allocatable :: first(:)      !! per sorted slot: its first pair in that pool
    integer(ip), allocatable :: count(:)      !! per sorted slot: number of pairs (0 for ghosts)
  end type pair_list

contains

  !! An empty list for n sorted slots and up to nthreads threads.
  subroutine pairs_init(list, n, nthreads)
    type(pair_list), intent(out) :: list
    integer(ip), intent(in) :: n, nthreads
    integer(ip) :: t
    allocate(list%pool(0:max(nthreads, 1) - 1), list%owner(n), list%first(n), list%count(n))
    list%owner = 0
    list%first = 1
    list%count = 0
    do t = 0, max(nthreads, 1) - 1
      list%pool(t)%used = 0
      allocate(list%pool(t)%code(0))
    end do
  end subroutine pairs_init

  !! Room for at least m pairs in the pool (the used ones kept).
  subroutine pool_reserve(pool, m)
    type(pair_pool), intent(inout) :: pool
    integer(ip), intent(in) :: m
    integer(ip), allocatable :: grown(:)
    if (m <= size(pool%code)) return
    allocate(grown(max(m, 2 * size(pool%code), 1024)))
    grown(1:pool%used) = pool%code(1:pool%used)
    call move_alloc(grown, pool%code)
  end subroutine pool_reserve

  !! The code of the neighbour in slot j found in slot range b.
  pure elemental integer(ip) function pair_code(j, b)
    integer(ip), intent(in) :: j, b
    pair_code = ior(ishft(j, range_bits), b)
  end function pair_code

  !! The neighbour's slot of a pair code.
  pure elemental integer(ip) function pair_slot(code)
    integer(ip), intent(in) :: code
    pair_slot = ishft(code, -range_bits)
  end function pair_slot

  !! The slot range (image shift) of a pair code.
  pure elemental integer(ip) function pair_range(code)
    integer(ip), intent(in) :: code
    pair_range = iand(code, 2_ip**range_bits - 1_ip)
  end function pair_range

end module sph2d_pairs
