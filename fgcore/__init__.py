"""FuncGrasp core library.

Packages by concern: ``dataset`` (procedural shapes, loaders, augmentation), ``render`` and
``views`` (single-view depth and the MCAP camera recording), ``sim`` (pybullet grasp
simulator), ``geometry`` (pose, completion, mesh extraction, confidence), ``primitives``
(sphere primitives and segmentation), ``nsgf`` (the Neural Surface Grasping Field),
``transfer`` and ``evaluation``; ``predict`` (``GraspPredictor``, the Python API). Shared plumbing: ``errors``, ``config``, ``artifacts``,
``gripper``, ``transforms``.
"""

from fgcore.lazy import lazy as _lazy  # aliased: the name `lazy` would hide the submodule fgcore.lazy

__version__ = "0.1.0"

__all__ = ["GraspPredictor", "Grasps"]

_api = _lazy("fgcore.predict.api")


def __getattr__(name: str):
    """``from fgcore import GraspPredictor`` without loading torch on ``import fgcore``."""
    if name in ("GraspPredictor", "Grasps"):
        return getattr(_api, name)
    raise AttributeError(f"module 'fgcore' has no attribute {name!r}")
