"""Visualisation helpers shared by every stage.

- :mod:`fgcore.viz.scene`: MCAP SceneUpdate writer (point clouds, meshes, grippers as line lists,
  frame transforms), deterministic bytes with explicit log times; open the files in Foxglove.
- :mod:`fgcore.viz.plots`: matplotlib (Agg) PNG helpers: shaded meshes, grippers coloured per
  grasp, point clouds, contact sheets of depth images.
- :mod:`fgcore.viz.wire`: the gripper wire model both use.
- :mod:`fgcore.viz.mcap_out`: the deterministic MCAP writer under ``scene`` and ``fgcore.views``.
"""
