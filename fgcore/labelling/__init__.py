"""Grasp labelling for any mesh: antipodal candidates (``antipodal``) judged by the simulator."""

from fgcore.labelling.antipodal import AntipodalConfig, label_mesh, sample_antipodal

__all__ = ["AntipodalConfig", "label_mesh", "sample_antipodal"]
