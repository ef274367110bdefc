"""Neural Surface Grasping Fields (paper Sec. III-B): a SIREN on the object surface that maps a
point to grasp validity q, approach a, tangential t and coarse width w.

Modules: ``siren`` (layers), ``model`` (the NSGF network, 6-D rotations, save/load), ``targets``
(per-point targets from a ``grasps/v1`` label set), ``losses``, ``fit`` (fitting loop),
``width`` (geometry-aware width search), ``infer`` (dense grasps from a fitted field),
``fields`` (analytic / voxel geometry fields for tests and ablations), ``source`` (the
fit_source stage's logic). Geometry enters through callables (``feature_fn``,
``occupancy_fn``, ``confidence_fn``), so this package does not import the geometry code.
"""
