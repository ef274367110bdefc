import math

import pytest
import torch

from fgcore.nsgf import losses


def test_validity_bce_known_values():
    assert losses.validity_loss(torch.zeros(4), torch.tensor([1, 0, 1, 0], dtype=torch.bool)).item() == pytest.approx(math.log(2))
    v = losses.validity_loss(torch.tensor([2.0]), torch.tensor([True])).item()
    assert v == pytest.approx(math.log(1 + math.exp(-2.0)))


def _frame(angle_z: float):
    c, s = math.cos(angle_z), math.sin(angle_z)
    b = torch.tensor([[c, s, 0.0]])
    t = torch.tensor([[-s, c, 0.0]])
    a = torch.tensor([[0.0, 0.0, 1.0]])
    return a, t, b


@pytest.mark.parametrize("mode", ["vector", "control_points"])
def test_rotation_loss_zero_at_target_and_its_roll(mode):
    a, t, _ = _frame(0.3)
    assert losses.rotation_loss(a, t, a, t, mode).item() == pytest.approx(0.0, abs=1e-7)
    assert losses.rotation_loss(a, -t, a, t, mode).item() == pytest.approx(0.0, abs=1e-7)  # 180-degree roll


def test_rotation_loss_known_values():
    a, t, _ = _frame(0.0)
    a90, t90, _ = _frame(math.pi / 2)
    # vector: same a, t rotated 90 degrees: ||t - t_gt||^2 = 2 either sign
    assert losses.rotation_loss(a90, t90, a, t, "vector").item() == pytest.approx(2.0)
    # control points: the four finger points move by |x| sqrt(2), the base point stays
    want = 4 * 0.05269 * math.sqrt(2) / 5
    assert losses.rotation_loss(a90, t90, a, t, "control_points").item() == pytest.approx(want, rel=1e-5)
    # opposite approach: ||a - a_gt||^2 = 4
    assert losses.rotation_loss(-a, t, a, t, "vector").item() == pytest.approx(4.0)
    with pytest.raises(ValueError):
        losses.rotation_loss(a, t, a, t, "nope")


def test_width_loss_known_value():
    p = torch.zeros(2, 3)
    b = torch.tensor([[1.0, 0, 0], [0, 1.0, 0]])
    w = torch.tensor([0.05, 0.03])
    pp = torch.tensor([[0.06, 0, 0], [0, 0.03, 0.02]])
    assert losses.width_loss(p, w, b, pp).item() == pytest.approx((0.01**2 + 0.02**2) / 2)


def test_baseline_regulariser_known_values():
    n = torch.tensor([[0.0, 0, 1], [0.0, 0, 1], [0.0, 0, 1]])
    b = torch.tensor([[0.0, 0, 1], [0.0, 0, -1], [1.0, 0, 0]])
    each = [losses.baseline_regulariser(b[i : i + 1], n[i : i + 1]).item() for i in range(3)]
    assert each == pytest.approx([0.0, 0.0, 3.0])  # aligned, anti-aligned (sign free), orthogonal: 2 + 1
    assert losses.baseline_regulariser(b, n).item() == pytest.approx(1.0)


def test_empty_valid_sets_give_zero_with_gradients():
    z = torch.zeros(0, 3, requires_grad=True)
    assert losses.rotation_loss(z, z, z, z).item() == 0.0
    assert losses.baseline_regulariser(z, z).item() == 0.0
    assert losses.width_loss(z, torch.zeros(0), z, z).item() == 0.0


def test_balanced_validity_loss_weights_the_classes_equally():
    # 1 valid and 3 invalid points, all predicted at logit 0 except one invalid at a known logit
    logit = torch.tensor([0.0, 0.0, 0.0, 2.0])
    valid = torch.tensor([True, False, False, False])
    lp = lambda x: math.log1p(math.exp(-x))  # -log sigmoid(x)  # noqa: E731
    ln = lambda x: math.log1p(math.exp(x))  # -log(1 - sigmoid(x))  # noqa: E731
    # weights: valid 4 / (2 * 1) = 2, invalid 4 / (2 * 3) = 2/3; the mean over the 4 points
    want = (2 * lp(0.0) + (2 / 3) * (2 * ln(0.0) + ln(2.0))) / 4
    got = losses.validity_loss(logit, valid, balanced=True).item()
    assert got == pytest.approx(want, rel=1e-6)
    assert losses.validity_loss(logit, valid).item() == pytest.approx((lp(0.0) + 2 * ln(0.0) + ln(2.0)) / 4, rel=1e-6)
    # a single class: the same as the plain loss
    allv = torch.ones(4, dtype=torch.bool)
    assert losses.validity_loss(logit, allv, balanced=True).item() == pytest.approx(losses.validity_loss(logit, allv).item(), rel=1e-6)
