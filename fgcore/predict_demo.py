"""A demo observation for ``funcgrasp predict``: an unseen procedural object on a table, ray cast.

``python -m fgcore.predict_demo <folder> [--category mug] [--seed 987654]`` writes what a user
would bring: ``depth.npy`` (float32 m), ``depth.png`` (uint16 mm), ``intrinsics.json``,
``mask.png``, ``T_world_cam.json``, a recording ``recording.mcap`` (``/camera/*`` topics, /tf),
and, for checking results, ``truth.json`` (T_world_obj) and ``truth_mesh.ply`` (canonical frame).
The object comes from ``fgcore.dataset.procedural.generate`` with a generator seed the augment
stage never uses (it seeds by a SHA-256 of the stage and index), so no training shape is it.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgcore.lazy import lazy
from fgcore.render.raycast import Table, render_depth
from fgcore.transforms import look_at, make_transform, rotation_about_z
from fgcore.views import View, write_views

Image = lazy("PIL.Image")
procedural = lazy("fgcore.dataset.procedural")

WIDTH, HEIGHT = 320, 240
"""Demo image size (px)."""
K_DEMO = np.array([[260.0, 0.0, 160.0], [0.0, 260.0, 120.0], [0.0, 0.0, 1.0]])
"""Demo pinhole intrinsics (px)."""


@dataclass
class DemoScene:
    """mesh: canonical trimesh; T_world_obj, T_world_cam: (4, 4); depth: (H, W) float32 m;
    mask: (H, W) bool; K: (3, 3)."""

    mesh: object
    T_world_obj: np.ndarray
    T_world_cam: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    K: np.ndarray


DEMO_TABLE = Table(-0.6, 0.6, -0.5, 0.5, floor_z=None)
"""The demo's table top: z = 0, 1.2 x 1.0 m centred on the world origin, no floor."""


def render(mesh, T_world_obj: np.ndarray, T_world_cam: np.ndarray, K: np.ndarray = K_DEMO, width: int = WIDTH,
           height: int = HEIGHT) -> tuple[np.ndarray, np.ndarray]:
    """Depth (H, W) float32 m (0 = miss) and object mask (H, W) bool of the canonical ``mesh`` at
    ``T_world_obj`` on ``DEMO_TABLE``, seen by an OpenCV camera at ``T_world_cam``: the render
    stage's ray caster (``fgcore.render.raycast.render_depth``), without its sensor noise."""
    return render_depth(mesh, K, width, height, T_world_cam, T_world_obj, table=DEMO_TABLE)


def demo_scene(category: str = "mug", seed: int = 987654, yaw: float = 0.7) -> DemoScene:
    """The object (canonical, upright, yawed by ``yaw`` rad) on a 1.2 x 1.0 m table seen from above-front."""
    mesh = procedural.generate(category, np.random.default_rng(seed)).mesh
    T_world_obj = make_transform(rotation_about_z(yaw), [0.02, -0.01, -mesh.bounds[0, 2]])
    h = float(mesh.extents[2])
    d = 0.35 + 1.2 * float(np.linalg.norm(mesh.extents))
    T_world_cam = look_at(np.array([0.02, -0.01, 0.0]) + d * np.array([0.72, -0.31, 0.62]), [0.02, -0.01, 0.45 * h])
    depth, mask = render(mesh, T_world_obj, T_world_cam)
    return DemoScene(mesh, T_world_obj, T_world_cam, depth, mask, K_DEMO.copy())


def write_demo(folder: str | Path, scene: DemoScene) -> dict[str, Path]:
    """Write the demo observation files (module docstring) into ``folder`` -> {name: path}."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    h, w = scene.depth.shape
    K = scene.K
    paths = {name: out / f for name, f in (("depth", "depth.npy"), ("depth_png", "depth.png"), ("intrinsics", "intrinsics.json"),
                                             ("mask", "mask.png"), ("T_world_cam", "T_world_cam.json"), ("mcap", "recording.mcap"),
                                             ("truth", "truth.json"), ("truth_mesh", "truth_mesh.ply"))}
    np.save(paths["depth"], scene.depth)
    Image.fromarray(np.round(scene.depth * 1000).astype(np.uint16)).save(paths["depth_png"])
    paths["intrinsics"].write_text(json.dumps({"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "width": w, "height": h}, indent=1))
    Image.fromarray(np.where(scene.mask, 255, 0).astype(np.uint8)).save(paths["mask"])
    paths["T_world_cam"].write_text(json.dumps(scene.T_world_cam.tolist()))
    write_views(paths["mcap"], [View("demo/0", scene.depth, K, scene.T_world_cam, mask=scene.mask, T_world_obj=scene.T_world_obj)])
    paths["truth"].write_text(json.dumps({"T_world_obj": scene.T_world_obj.tolist()}))
    scene.mesh.export(paths["truth_mesh"])
    return paths


def main(argv: list[str] | None = None) -> None:
    """CLI: ``python -m fgcore.predict_demo <folder> [--category mug] [--seed N]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder")
    ap.add_argument("--category", default="mug", choices=tuple(procedural.GENERATORS))
    ap.add_argument("--seed", type=int, default=987654)
    a = ap.parse_args(argv)
    paths = write_demo(a.folder, demo_scene(a.category, a.seed))
    print("\n".join(str(p) for p in paths.values()))


if __name__ == "__main__":
    main(sys.argv[1:])
