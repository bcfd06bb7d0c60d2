py.install_sources(
  '__init__.py', '__main__.py', 'case.py', 'cli.py', 'errors.py', 'materials.py',
  'observables.py', 'output.py', 'progress.py', 'reference.py', 'release.py', 'flume.py',
  'solver.py', 'terrain.py', 'guard.py', 'preflight.py', 'core.py',
  subdir: 'pysph2d')

# Model against measurements (issue 5): loader, effects, compare/diagnose, synthetic sets, shipped data.
py.install_sources('measurements.py', 'effects.py', 'compare.py', 'runcache.py', 'synthetic.py', 'measure_cli.py',
  'convergence.py',
  subdir: 'pysph2d')
install_subdir('data', install_dir: py.get_install_dir() / 'pysph2d')

# The diagnosis, one concept per module (issue 16).
py.install_sources('diagnose/__init__.py', 'diagnose/settings.py', 'diagnose/pool.py', 'diagnose/numerical.py',
  'diagnose/fitting.py', 'diagnose/evidence.py', 'diagnose/report.py', 'diagnose/runner.py',
  subdir: 'pysph2d/diagnose')

# Ensembles on local processes or Dask: the executor, the Sobol indices, the sweep (issue 15).
py.install_sources('sweep_cli.py', subdir: 'pysph2d')
py.install_sources('ensembles/__init__.py', 'ensembles/executor.py', 'ensembles/sobol.py', 'ensembles/sweep.py',
  'ensembles/maps.py', 'ensembles/cost.py', 'ensembles/calibrate.py',
  subdir: 'pysph2d/ensembles')
# Real terrain in, hazard maps out (issue 14): rasters, polygons, maps, VTU, site observables.
py.install_sources('georaster.py', 'maps.py', 'polygons.py', 'site.py', 'vtu.py', 'quicklook.py', 'site_compare.py',
  subdir: 'pysph2d')
