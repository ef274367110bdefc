"""Unsupervised semantic sphere primitives (paper Sec. III-A, after DualSDF).

Modules, one capability each:

- ``config``: the ``fit_primitives`` / ``train_segmentation`` params sections as frozen dataclasses.
- ``sdf``: signed-distance training samples per shape in the normalised canonical frame.
- ``model``: the sphere auto-decoder (latent per shape -> 256 spheres), its smooth-min SDF, the fit
  over a category, the frozen-decoder fit of test shapes, closest-primitive labels.
- ``segnet``: a small DGCNN-style point network from 2,048 surface points to 256 primitive labels.
- ``infer``: ``primitive_centres(model, points)``: labels by the net, Mean Shift per label.
- ``metrics``: segmentation accuracy, centre error, keypoint correspondence score and baselines.
- ``plot``: colour-coded primitives on several instances (PNG).
- ``pipeline``: the two stages' work (``fit_category``, ``train_category``).

Heavy imports (torch, open3d) stay inside these modules, never in ``fgcore.primitives`` itself.
"""

N_SPHERES = 256
"""Number of sphere primitives N_S (paper: 256)."""
