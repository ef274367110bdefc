"""fgcore.nsgf.optim.Adam: torch.optim.Adam's updates bit for bit, without importing torch._dynamo."""

import subprocess
import sys

import torch

from fgcore.nsgf import optim


def _model(seed: int) -> torch.nn.Module:
    torch.manual_seed(seed)
    return torch.nn.Sequential(torch.nn.Linear(3, 16), torch.nn.Tanh(), torch.nn.Linear(16, 2))


def _fit(model: torch.nn.Module, opt, steps: int = 25) -> list[float]:
    g = torch.Generator().manual_seed(1)
    losses = []
    for _ in range(steps):
        x = torch.randn(64, 3, generator=g)
        loss = (model(x) - x[:, :2].sin()).square().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return losses


def test_updates_equal_torch_adam_bit_for_bit():
    a, b = _model(0), _model(0)
    la = _fit(a, torch.optim.Adam(a.parameters(), lr=3e-3))
    lb = _fit(b, optim.Adam(b.parameters(), lr=3e-3))
    assert la == lb
    for pa, pb in zip(a.parameters(), b.parameters()):
        assert torch.equal(pa, pb)
    assert la[-1] < la[0]  # it did optimise


def test_a_parameter_without_gradient_is_left_alone():
    m = _model(0)
    frozen = m[2].bias
    frozen.requires_grad_(False)
    before = frozen.clone()
    opt = optim.Adam(m.parameters(), lr=1e-2)
    _fit(m, opt, steps=3)
    assert torch.equal(frozen, before)
    assert len(opt.state) == 3  # state only for the three parameters that had gradients


def test_does_not_import_dynamo():
    code = ("import sys, torch\nfrom fgcore.nsgf import optim\nm = torch.nn.Linear(2, 1)\no = optim.Adam(m.parameters(), lr=0.1)\n"
            "m(torch.ones(4, 2)).sum().backward()\no.step()\no.zero_grad()\nprint('torch._dynamo' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
