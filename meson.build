project('pysph2d', 'c', 'fortran', version: '0.1.0', meson_version: '>=1.4.0',
  default_options: ['buildtype=release', 'warning_level=1', 'b_ndebug=if-release'])

py = import('python').find_installation(pure: false)
np_dep = dependency('numpy')
# The f2py include dir may sit inside the source tree (a .venv there): meson then
# wants it relative to the project, so ask Python for the right form.
incdir_f2py = run_command(py, ['-c', '''import os, sys, numpy.f2py
inc, top = os.path.realpath(numpy.f2py.get_include()), os.path.realpath(sys.argv[1])
print(os.path.relpath(inc, top) if inc.startswith(top + os.sep) else inc)''',
  meson.current_source_dir()], check: true).stdout().strip()
f2py_dep = declare_dependency(include_directories: include_directories(incdir_f2py, is_system: true))

ff = meson.get_compiler('fortran')
debug = get_option('buildtype').startswith('debug')
# -fno-trapping-math: no FP traps are enabled, so gfortran may evaluate both arms of a merge and
# if-convert the branch-free pair loops into SIMD code; it changes no rounding (unlike -ffast-math).
fortran_args = ff.get_supported_arguments('-O3', '-funroll-loops', '-fno-finite-math-only', '-fno-trapping-math')
# Link-time optimisation lets the kernels (sph2d_kernels) inline into the pair loops of
# the other modules: one concept per module costs no call per neighbour pair.
lto_args = ff.get_supported_arguments('-flto=auto', '-fno-semantic-interposition')
inline_args = ff.get_supported_arguments('--param=max-inline-insns-auto=200')
# -march=native (meson option native, default on): FMA/AVX2 where the CPU has them, about
# 20 % fewer instructions per step; results move at round-off only. Off for a portable build.
# march (meson option, e.g. x86-64-v3) overrides native: the callgrind build of the regression check
# (tests/benchmarks/callgrind.py) uses a fixed ISA that valgrind can run and every x86-64 machine shares.
if get_option('march') != ''
  inline_args += ff.get_supported_arguments('-march=' + get_option('march'))
elif get_option('native')
  inline_args += ff.get_supported_arguments('-march=native')
endif
fortran_args += lto_args + inline_args
if debug
  fortran_args += ff.get_supported_arguments('-fcheck=all', '-fbacktrace', '-Wall')
endif
# The checking build (meson option checks; make check-fortran, docs/fortran_checks.md): no
# optimisation, LTO or -march, every run-time check, and locals that start as signalling NaNs and
# -999999 so that a value used before it is set shows. (-ffpe-trap acts only in a Fortran main
# program, not in this extension: pysph2d.core turns the traps on around each call of the core when
# PYSPH2D_FPE_TRAP is set.)
if get_option('checks')
  fortran_args = ff.get_supported_arguments('-O0', '-g', '-fcheck=all', '-fbacktrace', '-Wall',
    '-finit-real=snan', '-finit-integer=-999999', '-finit-derived', '-ffpe-trap=invalid,zero,overflow')
  lto_args = []
  inline_args = []
endif
c_args = debug ? ['-DF2PY_REPORT_ON_ARRAY_COPY=1'] : []
omp_dep = dependency('openmp', required: get_option('openmp'))

# One module per file, named after the module; f2py reads only sph2d_api.f90.
core_src = files(
  'fortran/sph2d_kinds.f90',
  'fortran/sph2d_layout.f90',
  'fortran/sph2d_kernels.f90',
  'fortran/sph2d_neighbours.f90',
  'fortran/sph2d_terrain.f90',
  'fortran/sph2d_rheology.f90',
  'fortran/sph2d_depth.f90',
  'fortran/sph2d_momentum.f90',
  'fortran/sph2d_walls.f90',
  'fortran/sph2d_ghosts.f90',
  'fortran/sph2d_step.f90',
  'fortran/sph2d_api.f90',
)
core_wrap = custom_target('_core_wrappers',
  input: 'fortran/sph2d_api.f90',
  output: ['_coremodule.c', '_core-f2pywrappers.f'],
  command: [py, '-m', 'numpy.f2py', '@INPUT@', '-m', '_core', '--lower',
            '--build-dir', '@OUTDIR@'])
py.extension_module('_core', [core_src, core_wrap, incdir_f2py / 'fortranobject.c'],
  dependencies: [np_dep, f2py_dep, omp_dep], fortran_args: fortran_args, c_args: c_args,
  link_args: lto_args + inline_args + (get_option('checks') ? [] : ff.get_supported_arguments('-O3')),
  install: true, subdir: 'pysph2d')

# meson-python installs only what is listed here.
subdir('pysph2d')
subdir('verification')
