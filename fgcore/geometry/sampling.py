"""The one surface sampler: area-uniform points on a mesh with their face normals.

Every stage that needs surface samples (SDF training samples, completion targets, primitive
labels, shape metrics, NSGF queries and targets, the canonicaliser's symmetry test) draws them
here, so one seed convention holds everywhere: ``seed`` is handed to trimesh as is.
"""

from __future__ import annotations

import numpy as np
import trimesh


def sample_surface(mesh: trimesh.Trimesh, n: int, seed: int | np.random.Generator,
                   dtype: type = np.float64) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) area-uniform surface points of ``mesh`` (in its frame) and their (n, 3) unit face normals.

    ``seed``: an int or a numpy ``Generator`` (drawn from; the same state gives the same samples,
    an int and a Generator give different draws). Both outputs are ``dtype``.
    """
    pts, face = trimesh.sample.sample_surface(mesh, int(n), seed=seed)
    return np.asarray(pts, dtype), np.asarray(mesh.face_normals[face], dtype)
