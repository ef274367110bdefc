"""Single-view table-top rendering: camera model, ray casting, depth noise, the render stage.

- :mod:`fgcore.render.config`: ``RenderConfig`` / ``NoiseConfig`` (params.yaml ``render``).
- :mod:`fgcore.render.camera`: Azure-Kinect-like intrinsics, table-top camera and object poses.
- :mod:`fgcore.render.raycast`: ``render_depth`` (open3d RaycastingScene + analytic table/floor).
- :mod:`fgcore.render.noise`: the switchable, seeded depth noise model.
- :mod:`fgcore.render.render`: views of one object; :mod:`fgcore.render.run`: the whole stage.
"""
