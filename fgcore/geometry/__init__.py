"""Single-view geometric inference (paper Sec. III-A).

- ``synth``: a small open3d depth renderer, table-top cameras and procedural shapes, used to make
  training views from meshes, by ``ShapeField.from_mesh``, by the tests and by the benchmarks.
- ``pose``: a learned category-level 7-DoF pose (R, t, s) estimator on the segmented partial cloud.
- ``tsdf``: the TSDF volume of one depth view in the normalised canonical cube.
- ``completion``: the 3D conv encoder-decoder from the TSDF volume to occupancy + 16 features.
- ``field``: ``ShapeField`` (occupancy, features, confidence) over the canonical cube.
- ``mise``: Occupancy Networks' multi-resolution iso-surface extraction + marching cubes.
- ``metrics``: IoU, Chamfer-L1, completeness, normal consistency, pose errors.
- ``data`` / ``infer``: training sets from pipeline artifacts and the per-view inference loop.
"""
