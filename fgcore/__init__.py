"""FuncGrasp core library.

Packages by concern: ``dataset`` (procedural shapes, loaders, augmentation), ``render`` and
``views`` (single-view depth and the MCAP camera recording), ``sim`` (pybullet grasp
simulator), ``geometry`` (pose, completion, mesh extraction, confidence), ``primitives``
(sphere primitives and segmentation), ``nsgf`` (the Neural Surface Grasping Field),
``transfer`` and ``evaluation``. Shared plumbing: ``errors``, ``config``, ``artifacts``,
``gripper``, ``transforms``.
"""

__version__ = "0.1.0"
