!! sph2d_kinds: the numeric kinds of the core (double precision reals, C ints).
!! Kinds come from iso_c_binding so that the f2py API file can use the same
!! kinds written out literally (f2py maps a kind from another module to C float).
module sph2d_kinds
  use, intrinsic :: iso_c_binding, only: c_double, c_int
  implicit none
  private
  public :: dp, ip, pi, omp_min_n
  integer, parameter :: dp = c_double
  integer, parameter :: ip = c_int
  !! OpenMP loops run on one thread below this many particles: there a step takes well under a
  !! millisecond and thread barriers would cost more than they save (on a loaded machine far more).
  integer(ip), parameter :: omp_min_n = 4096
  real(dp), parameter :: pi = 3.14159265358979323846264338327950288_dp
end module sph2d_kinds
