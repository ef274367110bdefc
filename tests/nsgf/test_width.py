import pytest
import torch

from fgcore import gripper
from fgcore.nsgf.fields import BoxField, SphereField
from fgcore.nsgf.width import refine_width


@pytest.mark.parametrize("w0", [0.01, 0.04, 0.059, 0.075])
def test_sphere_diameter_found_from_any_start(w0):
    f = SphereField(0.03)
    p = torch.tensor([[-0.03, 0.0, 0.0]])
    w, found = refine_width(f.occupancy, p, torch.tensor([[1.0, 0, 0]]), torch.tensor([w0]))
    assert found.item() and w.item() == pytest.approx(0.06, abs=2e-4)


def test_sphere_chords():
    f = SphereField(0.025)
    # chords at depth d below the top along x: length 2 sqrt(r^2 - y^2)
    ys = torch.tensor([0.0, 0.01, 0.02])
    half = torch.sqrt(0.025**2 - ys**2)
    p = torch.stack([-half, ys, torch.zeros(3)], 1)
    w, found = refine_width(f.occupancy, p, torch.tensor([[1.0, 0, 0]]).expand(3, 3), torch.full((3,), 0.02))
    assert found.all() and torch.allclose(w, 2 * half, atol=2e-4)


def test_box_width_and_oblique_baseline():
    f = BoxField([0.05, 0.2, 0.2])
    p = torch.tensor([[-0.025, 0.01, -0.03], [-0.025, 0.0, 0.0]])
    d = torch.nn.functional.normalize(torch.tensor([[1.0, 0, 0], [1.0, 0.3, 0]]), dim=-1)
    w, found = refine_width(f.occupancy, p, d, torch.tensor([0.03, 0.03]))
    assert found.all()
    assert w[0].item() == pytest.approx(0.05, abs=2e-4)
    assert w[1].item() == pytest.approx(0.05 / d[1, 0].item(), abs=2e-4)  # oblique chord


def test_too_wide_is_flagged_and_clamped():
    f = BoxField([0.12, 0.2, 0.2])
    w, found = refine_width(f.occupancy, torch.tensor([[-0.06, 0, 0]]), torch.tensor([[1.0, 0, 0]]), torch.tensor([0.2]))
    assert not found.item() and w.item() == pytest.approx(gripper.MAX_WIDTH)


def test_nearest_exit_is_chosen_for_two_walls():
    # two 1 cm slabs 3 cm apart: from the left face of the first, exits at 1 cm and 5 cm
    a, b = BoxField([0.01, 0.2, 0.2]), BoxField([0.01, 0.2, 0.2])
    occ = lambda x: torch.maximum(a.occupancy(x), b.occupancy(x - torch.tensor([0.04, 0.0, 0.0])))  # noqa: E731
    p = torch.tensor([[-0.005, 0, 0], [-0.005, 0, 0]])
    bb = torch.tensor([[1.0, 0, 0], [1.0, 0, 0]])
    w, found = refine_width(occ, p, bb, torch.tensor([0.012, 0.05]))
    assert found.all() and torch.allclose(w, torch.tensor([0.01, 0.05]), atol=2e-4)
