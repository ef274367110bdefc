"""FuncGrasp core library.

Packages by concern: ``dataset`` (procedural shapes, loaders, augmentation), ``render`` and
``views`` (single-view depth and the MCAP camera recording), ``sim`` (pybullet grasp
simulator), ``geometry`` (pose, completion, mesh extraction, confidence), ``primitives``
(sphere primitives and segmentation), ``nsgf`` (the Neural Surface Grasping Field),
``transfer`` and ``evaluation``; ``predict`` (``GraspPredictor``, the Python API). Shared plumbing: ``errors``, ``config``, ``artifacts``,
``gripper``, ``transforms``.
"""

import os as _os
import platform as _platform

PINNED_SIMD = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
}
"""Environment that caps numpy, torch (ATen), oneDNN and MKL at their AVX2 kernels on x86-64.

They choose their SIMD kernels by the CPU when they load, and the AVX-512 kernels round
differently: on an AVX-512 machine (AMD Zen 5, 24 Dec 2026) a cold ``dvc repro`` gave other bits
from ``augment`` on (its meshes, through numpy's AVX-512 math) and so other metrics than the
committed ``dvc.lock``, made on an AVX2 machine; with these set, augment, render and train_pose
gave the committed files bit for bit. Set here, before anything imports numpy, so that every
``funcgrasp`` stage (and any program that imports fgcore first) gets them; a variable already set
is left alone, and ``FUNCGRASP_NATIVE_SIMD=1`` turns the pin off (faster kernels, other bits).
It is a no-op on a machine without AVX-512 and off x86-64."""

if _os.environ.get("FUNCGRASP_NATIVE_SIMD") != "1" and _platform.machine().lower() in ("x86_64", "amd64"):
    for _k, _v in PINNED_SIMD.items():
        _os.environ.setdefault(_k, _v)

from fgcore.lazy import lazy as _lazy  # noqa: E402  (after the pin) aliased: the name `lazy` would hide the submodule fgcore.lazy

__version__ = "0.1.0"

__all__ = ["GraspPredictor", "Grasps"]

_api = _lazy("fgcore.predict.api")


def __getattr__(name: str):
    """``from fgcore import GraspPredictor`` without loading torch on ``import fgcore``."""
    if name in ("GraspPredictor", "Grasps"):
        return getattr(_api, name)
    raise AttributeError(f"module 'fgcore' has no attribute {name!r}")
