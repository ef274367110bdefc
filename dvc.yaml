# FuncGrasp DAG. Each stage: stages/<name>.py, `funcgrasp <name>`, params.yaml section <name>,
# outputs under artifacts/<name>/. Keep the DAG table in README.md true.
stages:
  augment:
    cmd: funcgrasp augment
    deps:
      - fgcore/dataset
      - fgcore/acronym.py
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/config.py
      - fgcore/errors.py
      - fgcore/geometry/__init__.py
      - fgcore/geometry/metrics.py
      - fgcore/geometry/sampling.py
      - fgcore/lazy.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - stages/augment.py
    params:
      - base.seed
      - base.categories
      - categories
      - augment
    outs:
      - artifacts/augment
  render:
    cmd: funcgrasp render
    deps:
      - artifacts/augment
      - fgcore/render
      - fgcore/viz
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/gripper.py
      - fgcore/lazy.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - fgcore/views
      - stages/render.py
    params:
      - base.seed
      - base.categories
      - base.threads
      - categories
      - render
    outs:
      - artifacts/render
  annotate_source:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp annotate_source --category ${item.category}
    deps:
      - artifacts/augment
      - fgcore/labelling
      - fgcore/sim
      - fgcore/viz
      - fgcore/acronym.py
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/canonical.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/geometry/__init__.py
      - fgcore/geometry/sampling.py
      - fgcore/grasps.py
      - fgcore/gripper.py
      - fgcore/lazy.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - fgcore/views
      - stages/annotate_source.py
    params:
      - base.seed
      - categories.${item.category}
      - annotate_source
      - sim
      - gripper
    outs:
      - artifacts/annotate_source/${item.category}
    metrics:
      - artifacts/annotate_source/${item.category}.metrics.json
  train_pose:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp train_pose --category ${item.category}
    deps:
      - artifacts/augment
      - artifacts/render
      - fgcore/geometry
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/checkpoint.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/lazy.py
      - fgcore/render/__init__.py
      - fgcore/render/camera.py
      - fgcore/render/config.py
      - fgcore/render/raycast.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - fgcore/views
      - fgcore/viz/__init__.py
      - fgcore/viz/mcap_out.py
      - stages/train_pose.py
    params:
      - base.seed
      - categories.${item.category}
      - base.threads
      - train_pose
    outs:
      - artifacts/train_pose/${item.category}
    metrics:
      - artifacts/train_pose/${item.category}.metrics.json
    plots:
      - artifacts/train_pose/${item.category}.curves:
          x: step
  train_completion:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp train_completion --category ${item.category}
    deps:
      - artifacts/augment
      - artifacts/render
      - artifacts/train_pose/${item.category}
      - fgcore/geometry
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/checkpoint.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/lazy.py
      - fgcore/render/__init__.py
      - fgcore/render/camera.py
      - fgcore/render/config.py
      - fgcore/render/raycast.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - fgcore/views
      - fgcore/viz/__init__.py
      - fgcore/viz/mcap_out.py
      - stages/train_completion.py
    params:
      - base.seed
      - categories.${item.category}
      - base.threads
      - train_completion
    outs:
      - artifacts/train_completion/${item.category}
    metrics:
      - artifacts/train_completion/${item.category}.metrics.json
    plots:
      - artifacts/train_completion/${item.category}.curves:
          x: step
  infer_geometry:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp infer_geometry --category ${item.category}
    deps:
      - artifacts/augment
      - artifacts/render
      - artifacts/train_pose/${item.category}
      - artifacts/train_completion/${item.category}
      - fgcore/geometry
      - fgcore/viz
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/checkpoint.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/gripper.py
      - fgcore/lazy.py
      - fgcore/render/__init__.py
      - fgcore/render/camera.py
      - fgcore/render/config.py
      - fgcore/render/raycast.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - fgcore/views
      - stages/infer_geometry.py
    params:
      - base.seed
      - categories.${item.category}
      - base.threads
      - train_completion
      - infer_geometry
    outs:
      - artifacts/infer_geometry/${item.category}
    metrics:
      - artifacts/infer_geometry/${item.category}.metrics.json
  fit_source:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp fit_source --category ${item.category}
    deps:
      - artifacts/annotate_source/${item.category}
      - artifacts/train_completion/${item.category}/model.pt
      - fgcore/geometry
      - fgcore/nsgf
      - fgcore/sim
      - fgcore/viz
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/checkpoint.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/grasps.py
      - fgcore/gripper.py
      - fgcore/lazy.py
      - fgcore/render/__init__.py
      - fgcore/render/camera.py
      - fgcore/render/config.py
      - fgcore/render/raycast.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - fgcore/views
      - stages/fit_source.py
    params:
      - base.seed
      - categories.${item.category}
      - base.threads
      - fit_source
      - sim
      - gripper
    outs:
      - artifacts/fit_source/${item.category}
    metrics:
      - artifacts/fit_source/${item.category}.metrics.json
    plots:
      - artifacts/fit_source/${item.category}.history.csv:
          x: iteration
          y: total
  fit_primitives:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp fit_primitives --category ${item.category}
    deps:
      - artifacts/augment
      - fgcore/primitives
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/checkpoint.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/geometry/__init__.py
      - fgcore/geometry/sampling.py
      - fgcore/lazy.py
      - fgcore/schemas.py
      - stages/fit_primitives.py
    params:
      - base.seed
      - categories.${item.category}
      - base.threads
      - fit_primitives
    outs:
      - artifacts/fit_primitives/${item.category}
    metrics:
      - artifacts/fit_primitives/${item.category}.metrics.json
  train_segmentation:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp train_segmentation --category ${item.category}
    deps:
      - artifacts/augment
      - artifacts/fit_primitives/${item.category}
      - fgcore/primitives
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/checkpoint.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/geometry/__init__.py
      - fgcore/geometry/sampling.py
      - fgcore/lazy.py
      - fgcore/schemas.py
      - stages/train_segmentation.py
    params:
      - base.seed
      - categories.${item.category}
      - base.threads
      - train_segmentation
    outs:
      - artifacts/train_segmentation/${item.category}
    metrics:
      - artifacts/train_segmentation/${item.category}.metrics.json
    plots:
      - artifacts/train_segmentation/${item.category}.curves:
          x: step
  transfer:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp transfer --category ${item.category}
    deps:
      - artifacts/infer_geometry/${item.category}
      - artifacts/render/views.parquet
      - artifacts/render/views.mcap
      - artifacts/annotate_source/${item.category}
      - artifacts/fit_source/${item.category}
      - artifacts/train_segmentation/${item.category}
      - fgcore/baselines
      - fgcore/geometry
      - fgcore/nsgf
      - fgcore/primitives
      - fgcore/sim
      - fgcore/transfer
      - fgcore/viz
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/checkpoint.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/grasps.py
      - fgcore/gripper.py
      - fgcore/lazy.py
      - fgcore/render/__init__.py
      - fgcore/render/camera.py
      - fgcore/render/config.py
      - fgcore/render/raycast.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - fgcore/views
      - stages/transfer.py
    params:
      - base.seed
      - categories.${item.category}
      - base.threads
      - transfer
      - sim
      - gripper
    outs:
      - artifacts/transfer/${item.category}
    metrics:
      - artifacts/transfer/${item.category}.metrics.json
  evaluate_real:
    matrix:
      category: ${base.categories}
    cmd: funcgrasp evaluate_real --category ${item.category}
    deps:
      - artifacts/annotate_source/${item.category}
      - artifacts/fit_source/${item.category}
      - artifacts/train_pose/${item.category}
      - artifacts/train_completion/${item.category}
      - artifacts/train_segmentation/${item.category}
      - fgcore/baselines
      - fgcore/geometry
      - fgcore/nsgf
      - fgcore/predict
      - fgcore/primitives
      - fgcore/sim
      - fgcore/transfer
      - fgcore/views
      - fgcore/viz
      - fgcore/acronym.py
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/checkpoint.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/canonical.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/evaluation/__init__.py
      - fgcore/evaluation/protocol.py
      - fgcore/evaluation/real.py
      - fgcore/evaluation/real_summary.py
      - fgcore/evaluation/stats.py
      - fgcore/grasps.py
      - fgcore/gripper.py
      - fgcore/lazy.py
      - fgcore/observation.py
      - fgcore/render/__init__.py
      - fgcore/render/camera.py
      - fgcore/render/config.py
      - fgcore/render/noise.py
      - fgcore/render/raycast.py
      - fgcore/render/render.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - params/sim_split.yaml
      - stages/evaluate_real.py
    params:
      - base.seed
      - base.threads
      - categories.${item.category}
      - evaluate_real
      - predict
      - transfer
      - sim
      - infer_geometry
      - render
      - gripper
    outs:
      - artifacts/evaluate_real/${item.category}
    metrics:
      - artifacts/evaluate_real/${item.category}.metrics.json:
          cache: false
  evaluate:
    cmd: funcgrasp evaluate
    deps:
      - artifacts/transfer
      - artifacts/evaluate_real
      - artifacts/augment/objects.parquet
      - artifacts/augment/meshes
      - artifacts/render/views.parquet
      - fgcore/evaluation
      - fgcore/sim
      - fgcore/artifacts.py
      - fgcore/categories.py
      - fgcore/config.py
      - fgcore/dataset/__init__.py
      - fgcore/dataset/objects.py
      - fgcore/errors.py
      - fgcore/grasps.py
      - fgcore/gripper.py
      - fgcore/lazy.py
      - fgcore/schemas.py
      - fgcore/transforms.py
      - fgcore/views
      - fgcore/viz/__init__.py
      - fgcore/viz/mcap_out.py
      - fgcore/viz/plots.py
      - fgcore/viz/wire.py
      - stages/evaluate.py
    params:
      - base.seed
      - base.categories
      - base.threads
      - categories
      - evaluate
      - sim
      - gripper
    outs:
      - artifacts/evaluate/results.parquet
      - artifacts/evaluate/report.md
      - artifacts/evaluate/success.png
    metrics:
      - artifacts/evaluate/metrics.json:
          cache: false
    plots:
      - artifacts/evaluate/plots/success.json:
          cache: false
          template: bar_horizontal
          x: omni
          y: category
      - artifacts/evaluate/plots/grasps.json:
          cache: false
          template: bar_horizontal
          x: grasps_per_object
          y: category
# Each matrix stage declares its own metrics and plots beside its category folder
# (artifacts/<stage>/<category>.metrics.json, .curves/, .history.csv: fgcore.artifacts.SIDECARS),
# so no category is named here.
metrics:
  - artifacts/augment/metrics.json
  - artifacts/render/metrics.json
