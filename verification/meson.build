py.install_sources(
  '__init__.py', 'analytical.py', 'common.py', 'registry.py', 'report.py', 'ritter.py',
  'cola.py',
  'bingham_uniform.py', 'cfl.py', 'lake_at_rest.py', 'conservation.py',
  subdir: 'verification')
