"""Closest-point normals and the friction-cone angle of a grasp's contacts (known answers)."""

import numpy as np
import trimesh

from fgcore.nsgf.surface import closest_fn, contact_angles

R = 0.03


def _chord(offset: float, z: float = 0.0) -> np.ndarray:
    """(1, 2, 3) contacts where the line y = offset crosses a radius-R circle at height z."""
    x = np.sqrt(R**2 - offset**2)
    return np.array([[[-x, offset, z], [x, offset, z]]])


def test_diameter_is_antipodal_and_an_off_centre_chord_is_asin_of_its_offset():
    closest = closest_fn(trimesh.creation.cylinder(radius=R, height=0.12, sections=128))
    assert contact_angles(closest, _chord(0.0))[0] < 1.5  # facet normals: within 180/128 deg
    for offset in (0.25 * R, 0.5 * R, 0.8 * R):
        expected = np.degrees(np.arcsin(offset / R))
        assert abs(contact_angles(closest, _chord(offset))[0] - expected) < 1.5


def test_a_thin_wall_counts_both_faces_alike_and_the_larger_angle_wins():
    plate = trimesh.creation.box([0.1, 0.1, 0.004])  # faces at z = +-2 mm
    closest = closest_fn(plate)
    straight = np.array([[[0.0, 0.0, -0.002], [0.0, 0.0, 0.002]]])
    assert contact_angles(closest, straight)[0] < 1e-3
    # one contact on the top face, the other on the side face x = 0.05: the axis is 45 deg from both
    slanted = np.array([[[0.046, 0.0, 0.002], [0.05, 0.0, -0.002]]])
    assert abs(contact_angles(closest, slanted)[0] - 45.0) < 1e-3
    assert contact_angles(closest, np.zeros((0, 2, 3))).shape == (0,)
