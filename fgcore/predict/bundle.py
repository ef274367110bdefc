"""The trained artifacts ``predict`` needs (``Bundle``, a folder in the artifacts/ layout) and the
networks and source loaded from it once per process (``load_models``)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fgcore.config import rng as make_rng
from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.predict import source_cache
from fgcore.predict.settings import Settings

geometry_train = lazy("fgcore.geometry.train")
segnet = lazy("fgcore.primitives.segnet")
torch = lazy("torch")
transfer_run = lazy("fgcore.transfer.run")


@dataclass(frozen=True)
class Bundle:
    """A folder of trained artifacts in the ``artifacts/`` layout (the default is ``artifacts``)."""

    root: Path = Path("artifacts")

    def files(self, category: str) -> dict[str, tuple[Path, str]]:
        """{name: (path, dvc target that makes it)} of everything predict needs for ``category``."""
        r, c = Path(self.root), category
        return {
            "pose": (r / "train_pose" / c / "model.pt", f"train_pose@{c}"),
            "completion": (r / "train_completion" / c / "model.pt", f"train_completion@{c}"),
            "segmentation": (r / "train_segmentation" / c / "model.pt", f"train_segmentation@{c}"),
            "nsgf": (r / "fit_source" / c / "nsgf.pt", f"fit_source@{c}"),
            "source_field": (r / "fit_source" / c / "field.npz", f"fit_source@{c}"),
            "source_mesh": (r / "annotate_source" / c / "mesh.ply", f"annotate_source@{c}"),
            "source_grasps": (r / "annotate_source" / c / "source_grasps.parquet", f"annotate_source@{c}"),
        }

    def require(self, category: str) -> dict[str, Path]:
        """The files of ``category``, or a one-line error naming the first missing one and its target."""
        out = {}
        for name, (path, target) in self.files(category).items():
            if not path.is_file():
                raise FuncGraspError(f"{path}: missing trained artifact; run `dvc repro {target}` (or pass --bundle)")
            out[name] = path
        return out


@dataclass
class Models:
    """The loaded networks and prepared source of one category (cached per process)."""

    pose: Any
    pose_n_points: int
    completion: Any
    resolution: int
    trunc_voxels: float
    segmentation: Any
    source: Any
    seconds: dict


_CACHE: dict[tuple, Models] = {}

SOURCE_FILES = ("segmentation", "nsgf", "source_field", "source_mesh", "source_grasps")
"""The bundle files the prepared source is made from (its machine-cache key, ``source_cache``)."""


def _stamp(paths: dict[str, Path]) -> tuple:
    return tuple((k, str(p.resolve()), p.stat().st_mtime_ns, p.stat().st_size) for k, p in sorted(paths.items()))


def load_models(bundle: Bundle, category: str, settings: Settings) -> tuple[Models, bool]:
    """The category's networks and its prepared source (``prepare_source``), cached per process
    by file identity and settings -> (models, cache_hit); the prepared source also on this machine
    across processes (``fgcore.predict.source_cache``)."""
    paths = bundle.require(category)
    key = (category, _stamp(paths), settings.transfer, settings.sim, settings.base.seed)
    if key in _CACHE:
        return _CACHE[key], True
    torch.set_num_threads(settings.base.threads)
    t0 = time.perf_counter()
    pose, pose_blob = geometry_train.load_pose_model(paths["pose"])
    comp, comp_blob = geometry_train.load_completion_model(paths["completion"])
    seg = segnet.load_segnet(paths["segmentation"])
    t1 = time.perf_counter()
    inp = transfer_run.TransferInputs(geometry=Path(), views_index=Path(), views_mcap=Path(), source=paths["source_mesh"].parent,
                                      fit_source=paths["nsgf"].parent, segmentation=paths["segmentation"])
    skey = source_cache.source_key({k: paths[k] for k in SOURCE_FILES}, category, settings.transfer, settings.sim,
                                   settings.base.seed, settings.base.threads)
    source = transfer_run._load_source(inp, settings.transfer, seg, make_rng(settings.base, "predict", category, "source"), settings.sim,
                                       prepared=source_cache.cached_source(skey))
    t2 = time.perf_counter()
    ccfg = comp_blob["config"]
    models = Models(pose, int(pose_blob["config"]["n_points"]), comp, int(ccfg["resolution"]), float(ccfg["trunc_voxels"]),
                    seg, source, {"s_load_models": t1 - t0, "s_prepare_source": t2 - t1})
    _CACHE.clear()  # one category's models at a time keeps memory small
    _CACHE[key] = models
    return models, False


