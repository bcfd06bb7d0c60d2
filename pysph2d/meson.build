py.install_sources(
  '__init__.py', '__main__.py', 'case.py', 'cli.py', 'errors.py', 'materials.py',
  'observables.py', 'output.py', 'progress.py', 'reference.py', 'release.py',
  'solver.py', 'terrain.py',
  subdir: 'pysph2d')
