# FuncGrasp DAG. Each stage: stages/<name>.py, `funcgrasp <name>`, params.yaml section <name>,
# outputs under artifacts/<name>/. Keep the DAG table in README.md true.
stages:
  augment:
    cmd: funcgrasp augment
    deps:
      - fgcore/dataset
      - fgcore/artifacts.py
      - fgcore/config.py
      - stages/augment.py
    params:
      - base
      - augment
    outs:
      - artifacts/augment
  render:
    cmd: funcgrasp render
    deps:
      - artifacts/augment
      - fgcore/render
      - fgcore/views.py
      - fgcore/viz
      - fgcore/dataset/objects.py
      - fgcore/artifacts.py
      - fgcore/config.py
      - fgcore/transforms.py
      - stages/render.py
    params:
      - base
      - render
    outs:
      - artifacts/render
metrics:
  - artifacts/augment/metrics.json
  - artifacts/render/metrics.json
