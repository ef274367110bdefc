"""benchmarks.grasp_factors: success regrouped by quintile and friction-cone angle (known answers)."""

from benchmarks.grasp_factors import summarize


def test_summary_bins_and_quintiles_known_answers():
    grasps = [{"success": i % 2 == 0, "reason": "success" if i % 2 == 0 else "dropped_shaking", "confidence": float(i),
               "width": 0.01 * i, "height": 0.0, "angle_deg": 5.0 if i < 6 else 60.0} for i in range(10)]
    s = summarize(grasps)
    assert s["n"] == 10 and s["success"] == 0.5 and s["reasons"] == {"success": 5, "dropped_shaking": 5}
    angle = {b["from"]: (b["n"], b["success"]) for b in s["by_contact_angle"]}
    assert angle[0.0] == (6, 0.5) and angle[45.0] == (4, 0.5) and angle[10.0] == (0, None)
    q = s["by_confidence_quintile"]
    assert [b["n"] for b in q] == [2, 2, 2, 2, 2] and all(b["success"] == 0.5 for b in q)
    assert summarize([]) == {"n": 0, "success": None, "reasons": {}}
