py.install_sources(
  '__init__.py', 'analytical.py', 'common.py', 'registry.py', 'report.py', 'ritter.py',
  'cola.py', 'paper_runs.py', 'fig3_rheology.py', 'fig9_mesh.py',
  'fig6_tip_width.py', 'fig10_k_effect.py', 'fig11_outlines.py', 'paper.py',
  'bingham_uniform.py', 'cfl.py', 'lake_at_rest.py', 'conservation.py', 'stoker.py', 'strip.py', 'mangeney_slope.py', 'coussot_deposit.py', 'thacker.py', 'huppert.py',
  'measurements.py', 'trials.py', 'flume_convergence.py',
  'bench.py', 'gridflow.py', 'gridflow_rheology.py', 'grid_sets.py', 'code_to_code.py', 'detectability.py',
  subdir: 'verification')
py.install_sources('data/cola_paper.toml', subdir: 'verification/data')
