"""Repair or reject: each defect is fixed and recorded, or rejected with its reason."""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore.dataset.repair import REASONS, repair


def _box() -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(0.02, 0.03, 0.04))


def test_clean_mesh_untouched():
    r = repair(_box())
    assert r.rejection is None and r.actions == []
    assert r.mesh.volume == np.float64(_box().volume) or abs(r.mesh.volume - _box().volume) < 1e-12


def test_unmerged_vertices_are_merged():
    b = _box()
    soup = trimesh.Trimesh(b.vertices[b.faces].reshape(-1, 3), np.arange(len(b.faces) * 3).reshape(-1, 3), process=False)
    assert not soup.is_watertight
    r = repair(soup)
    assert "merged_vertices" in r.actions and r.mesh.is_watertight
    assert abs(r.mesh.volume - b.volume) < 1e-12


def test_degenerate_and_duplicate_faces_dropped():
    b = _box()
    faces = np.vstack([b.faces, b.faces[:1], [[0, 0, 1]]])
    r = repair(trimesh.Trimesh(b.vertices, faces, process=False))
    assert "dropped_degenerate_faces:2" in r.actions
    assert r.mesh.is_watertight and len(r.mesh.faces) == 12


def test_several_components_keep_largest():
    small = trimesh.creation.box(extents=(0.005, 0.005, 0.005))
    small.apply_translation((0.1, 0, 0))
    both = trimesh.util.concatenate([_box(), small])
    r = repair(both)
    assert "kept_largest_of_2_components" in r.actions
    assert abs(r.mesh.volume - _box().volume) < 1e-12


def test_hole_filled_and_inverted_fixed():
    b = _box()
    holed = trimesh.Trimesh(b.vertices, b.faces[1:], process=False)
    r = repair(holed)
    assert "filled_holes" in r.actions and r.mesh.is_watertight
    assert abs(r.mesh.volume - b.volume) < 1e-12
    flipped = trimesh.Trimesh(b.vertices, b.faces[:, ::-1], process=False)
    r = repair(flipped)
    assert "inverted" in r.actions and r.mesh.volume > 0


def test_rejections_with_reasons():
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int), process=False)
    assert repair(empty).rejection == "empty"
    b = _box()
    v = b.vertices.copy()
    v[0, 1] = np.nan
    assert repair(trimesh.Trimesh(v, b.faces, process=False)).rejection == "nan_vertices"
    # an open annulus: holes that cannot be filled into a closed surface
    ring = trimesh.creation.annulus(0.01, 0.02, height=0.01)
    open_tube = trimesh.Trimesh(ring.vertices, ring.faces[np.abs(ring.face_normals[:, 2]) < 0.5], process=False)
    r = repair(open_tube)
    assert r.rejection == "not_watertight" and r.mesh is None
    assert set(REASONS) >= {"empty", "nan_vertices", "not_watertight"}


def test_input_not_modified():
    b = _box()
    holed = trimesh.Trimesh(b.vertices.copy(), b.faces[1:].copy(), process=False)
    n = len(holed.faces)
    repair(holed)
    assert len(holed.faces) == n


def test_intersecting_parts_voxel_remeshed_into_one():
    a = trimesh.creation.box(extents=(0.06, 0.02, 0.02))
    b = trimesh.creation.box(extents=(0.02, 0.02, 0.06))
    b.apply_translation((0.0, 0.0, 0.03))
    parts = trimesh.util.concatenate([a, b])  # a "T" as two overlapping closed parts
    union_volume = a.volume + b.volume - 0.02 * 0.02 * 0.01
    plain = repair(parts)
    assert "kept_largest_of_2_components" in plain.actions
    assert abs(plain.mesh.volume - a.volume) < 1e-12  # without re-meshing one part is lost
    r = repair(parts, remesh_resolution=64)
    assert "voxel_remeshed:64" in r.actions and r.mesh.is_watertight and len(r.mesh.faces) <= 20000
    pitch = 0.06 / 64
    assert union_volume < r.mesh.volume < union_volume * 1.15  # grows by about half a voxel a side
    assert np.allclose(r.mesh.bounds, parts.bounds, atol=1.5 * pitch)


def test_open_cavity_stays_open_after_remesh(generated):
    mug = generated["mug"][0]
    r0 = repair(mug.mesh, remesh_resolution=64)
    assert r0.actions == []  # clean meshes are not re-meshed
    from fgcore.dataset.repair import voxel_remesh

    v = voxel_remesh(mug.mesh, 96, max_faces=0)
    assert v.is_watertight
    assert not v.contains([mug.keypoints["cavity_bottom"] + [0, 0, 0.015]])[0]  # cavity not filled
    assert not v.contains([mug.keypoints["handle_hole"]])[0]  # handle hole kept
    assert mug.mesh.volume < v.volume < 1.35 * mug.mesh.volume  # thin walls grow by ~1 voxel
