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


def test_exit_fn_picks_the_exit_nearest_near():
    """From inside a tube's wall along a diameter: exits at the wall's inner face (4 mm) and the far
    side's outer face (64 mm); ``near`` picks between them, entries never count, None = the first hit."""
    from fgcore.nsgf.surface import exit_fn

    tube = trimesh.creation.annulus(r_min=0.028, r_max=0.032, height=0.1, sections=256)
    f = exit_fn(tube)
    o, d = np.array([[-0.0315, 0.0, 0.0]] * 3), np.array([[1.0, 0.0, 0.0]] * 3)
    np.testing.assert_allclose(f(o, d), 0.0035, atol=2e-4)
    np.testing.assert_allclose(f(o, d, np.array([0.0, 0.06, 0.0605])), [0.0035, 0.0635, 0.0635], atol=2e-4)  # 0.0595 (an entry) never
    assert np.isinf(f(np.array([[0.0, 0.0, 0.2]]), np.array([[1.0, 0.0, 0.0]]), np.array([0.01])))[0]
