# The repository keeps the ladder in a top-level verification/ folder, but it is installed under the
# package's name as pysph2d.verification, never as a generic top-level `verification` package.
py.install_sources(
  '__init__.py', 'analytical.py', 'common.py', 'registry.py', 'report.py', 'ritter.py',
  'cola.py', 'paper_runs.py', 'fig3_rheology.py', 'fig9_mesh.py',
  'fig6_tip_width.py', 'fig10_k_effect.py', 'fig11_outlines.py', 'paper.py',
  'bingham_uniform.py', 'cfl.py', 'lake_at_rest.py', 'conservation.py', 'stoker.py', 'strip.py', 'mangeney_slope.py', 'coussot_deposit.py', 'thacker.py', 'huppert.py',
  'against_measurements.py', 'trials.py', 'flume_convergence.py',
  'bench.py', 'captions.py', 'gridflow.py', 'gridflow_rheology.py', 'grid_sets.py', 'code_to_code.py', 'detectability.py',
  'front_check.py', 'site_maps.py',
  subdir: 'pysph2d/verification')
install_subdir('data', install_dir: py.get_install_dir() / 'pysph2d' / 'verification')
