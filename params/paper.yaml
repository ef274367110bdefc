# The paper's sizes (Sec. IV and implementation details), for bigger hardware than the 2-core
# default. Apply with `python -m fgcore.profiles paper --write` (then `dvc repro`), or pass the
# keys you need with `dvc exp run -S ...`. Needs real data: ShapeNetCore v2 for the category
# meshes (1,548 mugs / 1,296 bowls / 1,275 bottles after augmentation) and the three ACRONYM
# source objects of TransGrasp for the labels.
augment:
  source: shapenet
  root: /data/ShapeNetCore.v2          # set to your copy
  n_base: {mug: 172, bowl: 144, bottle: 255}   # x9 / x9 / x5 with augmentation
render:
  views_per_object: 100
  test_views_per_object: 100
annotate_source:
  mode: acronym                        # FleX labels of the TransGrasp source objects
  labels: flex
fit_primitives:
  iterations: 5000
train_segmentation:
  iterations: 10000
  batch_size: 12
categories:                          # a category's own training steps (the default mug's 1,200) would undo the 10,000
  mug: {overrides: {train_segmentation: {iterations: 10000}}}
train_pose:
  iterations: 20000
train_completion:
  iterations: 20000
  max_views: 0
fit_source:
  fit: {iterations: 200, lr: 0.0001, points_per_iteration: 2000}
  sim_grasps: 0
transfer:
  max_targets: 0                       # every test object
  max_per_primitive: 5
  fit: {iterations: 40}
evaluate:
  max_scored: 0                        # score every valid grasp
evaluate_real:
  simulate: true                       # the real test set in the simulator too (its decompositions take ~25 min on 2 cores once)
