"""Correspondence score and centre error on known answers."""

from __future__ import annotations

import numpy as np
import pytest

from fgcore.primitives.metrics import centre_error, correspondence_score, nearest_present


def test_nearest_present_skips_nan():
    c = np.array([[0, 0, 0], [np.nan, np.nan, np.nan], [1, 0, 0]], dtype=float)
    assert nearest_present(c, np.array([0.1, 0, 0])) == 0
    assert nearest_present(c, np.array([0.9, 0, 0])) == 2
    assert nearest_present(np.full((2, 3), np.nan), np.zeros(3)) == -1


def test_correspondence_known_answer():
    # B is A translated by t: primitives move with the shape, keypoints too.
    rng = np.random.default_rng(0)
    cA = rng.uniform(-0.05, 0.05, size=(20, 3))
    t = np.array([0.02, 0.0, 0.0])
    surfA = rng.uniform(-0.05, 0.05, size=(500, 3))
    kA = {"top": cA[3] + [0.001, 0, 0], "side": cA[7]}
    centres = {"A": cA, "B": cA + t}
    keypoints = {"A": kA, "B": {k: v + t for k, v in kA.items()}}
    surfaces = {"A": surfA, "B": surfA + t}
    out = correspondence_score(centres, keypoints, surfaces, {"A": 0.1, "B": 0.1})
    assert out["pairs"] == 2 and out["cases"] == 4 and out["missing"] == 0
    assert out["transfer_m"] == pytest.approx(0.0, abs=1e-12)
    assert out["centre_m"] == pytest.approx(0.0005, abs=1e-12)  # (0.001 + 0) / 2
    assert out["identity_m"] == pytest.approx(0.02)
    assert out["identity_norm"] == pytest.approx(0.2)


def test_missing_primitive_on_b_is_counted():
    cA = np.array([[0, 0, 0], [1, 0, 0]], dtype=float)
    cB = np.array([[np.nan] * 3, [1, 0, 0]])
    out = correspondence_score({"A": cA, "B": cB}, {"A": {"k": np.zeros(3)}, "B": {"k": np.zeros(3)}},
                               {"A": cA, "B": cA}, {"A": 1.0, "B": 1.0})
    # A->B: nearest on A is 0, missing on B; B->A: nearest present on B is 1, present on A
    assert out["cases"] == 2 and out["missing"] == 0.5


def test_centre_error():
    ref = np.array([[0, 0, 0], [1, 0, 0], [np.nan] * 3, [0, 1, 0]], dtype=float)
    pred = np.array([[0, 0, 0.1], [np.nan] * 3, [2, 2, 2], [0, 1, 0.3]], dtype=float)
    out = centre_error(pred, ref)
    assert out["error_m"] == pytest.approx(0.2)
    assert out["missing"] == pytest.approx(1 / 3)
    assert out["spurious"] == pytest.approx(1 / 3)
    assert (out["n_ref"], out["n_pred"]) == (3, 3)
