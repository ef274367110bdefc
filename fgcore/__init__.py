"""FuncGrasp core library.

Packages by concern: ``dataset`` (procedural shapes, loaders, augmentation), ``render`` and
``views`` (single-view depth and the MCAP camera recording), ``sim`` (pybullet grasp
simulator), ``geometry`` (pose, completion, mesh extraction, confidence), ``primitives``
(sphere primitives and segmentation), ``nsgf`` (the Neural Surface Grasping Field),
``transfer`` and ``evaluation``; ``predict`` (``GraspPredictor``, the Python API). Shared plumbing: ``errors``, ``config``, ``artifacts``,
``gripper``, ``transforms``.
"""

__version__ = "0.1.0"

__all__ = ["GraspPredictor", "Grasps"]


def __getattr__(name: str):
    """``from fgcore import GraspPredictor`` without loading torch on ``import fgcore``."""
    if name in ("GraspPredictor", "Grasps"):
        # deferred: heavy dependency (fgcore.predict); `import fgcore` stays light
        from fgcore.predict import api

        return getattr(api, name)
    raise AttributeError(f"module 'fgcore' has no attribute {name!r}")
