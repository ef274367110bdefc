"""A dynamo-free Adam for the short fits on ``funcgrasp predict``'s path (the NSGF fine-tuning).

``torch.optim.Optimizer``'s constructor (``add_param_group``, decorated ``@torch._disable_dynamo``)
imports ``torch._dynamo`` on first use, for an optimiser that never compiles anything: the NSGF
fine-tuning step of a ``funcgrasp predict`` process took 1.9-2.8 s with ``torch.optim.Adam`` and
0.5-1.1 s with this one on the 2-core machine (``benchmarks/results/predict_cli_22dec_b*.json``).
``Adam`` here keeps the same state (float32 step counters, zero moments) and calls torch's own
single-tensor Adam kernel (``torch.optim.adam._single_tensor_adam``, the path ``torch.optim.Adam``
takes for CPU tensors), so its updates equal ``torch.optim.Adam``'s bit for bit
(``tests/nsgf/test_optim.py``). Where that private function is missing (another torch than the pinned
one) it falls back to ``torch.optim.Adam`` itself: same numbers, only the import cost returns.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch

try:  # torch's own kernel; private, so checked by tests/nsgf/test_optim.py on the pinned torch
    from torch.optim.adam import _single_tensor_adam
except ImportError:  # pragma: no cover - another torch version
    _single_tensor_adam = None


class Adam:
    """``torch.optim.Adam(params, lr, betas, eps)`` (no weight decay, no amsgrad) for CPU tensors.

    ``step()`` updates the parameters that have a gradient; ``zero_grad(set_to_none=True)`` as
    torch's. State is created at a parameter's first update, as torch does.
    """

    def __init__(self, params: Iterable[torch.Tensor], lr: float = 1e-3, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        self.params = list(params)
        self.lr, self.betas, self.eps = float(lr), (float(betas[0]), float(betas[1])), float(eps)
        self._fallback = torch.optim.Adam(self.params, lr=lr, betas=betas, eps=eps) if _single_tensor_adam is None else None
        self.state: dict[int, dict[str, torch.Tensor]] = {}

    def zero_grad(self, set_to_none: bool = True) -> None:
        if self._fallback is not None:
            return self._fallback.zero_grad(set_to_none=set_to_none)
        for p in self.params:
            if p.grad is None:
                continue
            if set_to_none:
                p.grad = None
            else:
                p.grad.detach_().zero_()

    @torch.no_grad()
    def step(self) -> None:
        if self._fallback is not None:
            return self._fallback.step()
        ps, grads, m, v, steps = [], [], [], [], []
        for i, p in enumerate(self.params):
            if p.grad is None:
                continue
            if p.grad.is_sparse or p.is_complex() or p.device.type != "cpu":
                raise ValueError("fgcore.nsgf.optim.Adam handles dense real CPU tensors only")
            s = self.state.get(i)
            if s is None:
                s = self.state[i] = {"step": torch.tensor(0.0, dtype=torch.float32),
                                     "exp_avg": torch.zeros_like(p, memory_format=torch.preserve_format),
                                     "exp_avg_sq": torch.zeros_like(p, memory_format=torch.preserve_format)}
            ps.append(p)
            grads.append(p.grad)
            m.append(s["exp_avg"])
            v.append(s["exp_avg_sq"])
            steps.append(s["step"])
        if ps:
            _single_tensor_adam(ps, grads, m, v, [], steps, None, None, amsgrad=False, has_complex=False,
                                beta1=self.betas[0], beta2=self.betas[1], lr=self.lr, weight_decay=0.0, eps=self.eps,
                                maximize=False, capturable=False, differentiable=False, decoupled_weight_decay=False)
