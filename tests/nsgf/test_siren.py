import math

import numpy as np
import torch
from scipy import stats

from fgcore.nsgf.siren import OMEGA_0, SineLayer, siren_bound, siren_mlp


def test_weights_within_sitzmann_bounds():
    g = torch.Generator().manual_seed(0)
    first = SineLayer(19, 128, first=True, generator=g)
    hidden = SineLayer(128, 128, generator=g)
    assert first.linear.weight.abs().max() <= 1 / 19
    assert hidden.linear.weight.abs().max() <= math.sqrt(6 / 128) / OMEGA_0
    # uniform, so the spread fills the bound: std of U(-c, c) is c / sqrt(3)
    c = siren_bound(128, first=False)
    assert abs(hidden.linear.weight.std().item() - c / math.sqrt(3)) < 0.05 * c


def test_activations_stay_arcsine_through_depth():
    """Sitzmann et al.'s result: hidden pre-activations ~N(0, 1), activations arcsine on [-1, 1]."""
    g = torch.Generator().manual_seed(1)
    net = siren_mlp(3, 256, 256, 6, first=True, last_activation=True, generator=g)
    x = torch.rand(4096, 3, generator=g) * 2 - 1
    pooled = []
    with torch.no_grad():
        h = x
        for i, layer in enumerate(net):
            pre = layer.omega_0 * (h @ layer.linear.weight.T)  # the weight term (bias adds U(-w, w))
            h = layer(h)
            if i == 0:
                continue  # the first layer sees raw coordinates
            assert 0.9 < pre.std().item() < 1.1, (i, pre.std().item())
            a = h.flatten().numpy()[::7]
            assert abs(a.std() - math.sqrt(0.5)) < 0.03, (i, a.std())
            assert abs(np.mean(a)) < 0.1
            pooled.append(a)
    pooled = np.concatenate(pooled)
    arcsine = stats.arcsine(loc=-1, scale=2)
    assert stats.kstest(pooled, arcsine.cdf).statistic < 0.03
    # the test can fail: a uniform distribution on [-1, 1] is ~0.08 away from arcsine
    assert stats.kstest(np.linspace(-1, 1, 10001), arcsine.cdf).statistic > 0.06


def test_linear_last_layer_is_not_sine():
    g = torch.Generator().manual_seed(2)
    net = siren_mlp(8, 16, 2, 3, first=False, last_activation=False, generator=g)
    layer = net[-1]
    x = torch.randn(5, 16)
    assert torch.allclose(layer(x), layer.linear(x))
