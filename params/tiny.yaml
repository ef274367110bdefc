# Tiny overrides of params.yaml for the end-to-end test (tests/test_e2e.py): the whole DAG on a
# few objects and a few iterations. Deep-merged over params.yaml; not a profile for results.
base:
  categories: [mug]
augment:
  n_base: {mug: 3, bowl: 2, bottle: 2}
  test_fraction: 0.34
render:
  views_per_object: 2
  test_views_per_object: 1
annotate_source:
  n_grasps: 200
train_pose:
  iterations: 30
  synth: {views_per_object: 1}
train_completion:
  iterations: 60
  max_views: 24
  synth: {views_per_object: 1}
infer_geometry:
  threshold: 0.3        # tiny completion nets are under-confident
  n_eval_points: 2000
  n_iou_points: 5000
  figure_views: 1
fit_primitives:
  n_spheres: 32
  iterations: 60
  test_iterations: 10
  max_error: 1.0        # tiny fits are coarse; accept them (never for results)
  n_near: 1500
  n_uniform: 500
  label_points: 1024
  plot_instances: 2
categories:                 # the registry's own training steps (the mug's 1,200) would undo the 30 below
  mug: {overrides: {train_segmentation: {iterations: 30}}}
train_segmentation:
  iterations: 30
  n_points: 512
  eval_every: 5
  log_every: 5
fit_source:
  targets: {n_surface: 3000}
  fit: {iterations: 100}
  infer: {n_points: 1000}
  sim_grasps: 20
transfer:
  max_targets: 1
  max_per_primitive: 20
  fit: {iterations: 5}
  targets: {n_surface: 0}
  infer: {n_points: 1000}
evaluate:
  max_scored: 8
evaluate_real:
  limit: 1              # one real object per category where ../shared/data is present
