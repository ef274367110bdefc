"""SIREN layers (Sitzmann et al. 2020): ``sin(omega_0 * (W x + b))`` with their initialisation.

First layer: W ~ U(-1/in, 1/in); later layers: W ~ U(-sqrt(6/in)/omega_0, +sqrt(6/in)/omega_0),
so that pre-activations stay ~N(0, 1)-like and activations stay arcsine-distributed through depth.
Biases follow PyTorch's default U(-1/sqrt(in), 1/sqrt(in)). All initialisation draws from an
explicit ``torch.Generator`` (no global randomness).
"""

from __future__ import annotations

import math

import torch
from torch import nn

OMEGA_0 = 30.0
"""Sitzmann et al.'s frequency factor."""


def siren_bound(in_features: int, first: bool, omega_0: float = OMEGA_0) -> float:
    """Half-width of the uniform weight initialisation of a SIREN layer."""
    return 1.0 / in_features if first else math.sqrt(6.0 / in_features) / omega_0


class SineLayer(nn.Module):
    """``y = sin(omega_0 * (W x + b))``; with ``activation=False`` a plain linear layer with the
    SIREN weight initialisation (used as the last layer of a head).

    Shapes: x (N, in_features) -> (N, out_features).
    """

    def __init__(
        self,
        in_features: int,
        out_features: int,
        *,
        first: bool = False,
        omega_0: float = OMEGA_0,
        activation: bool = True,
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.omega_0 = float(omega_0)
        self.first = bool(first)
        self.activation = bool(activation)
        self.linear = nn.Linear(in_features, out_features)
        with torch.no_grad():
            w = siren_bound(in_features, first, omega_0)
            nn.init.uniform_(self.linear.weight, -w, w, generator=generator)
            bb = 1.0 / math.sqrt(in_features)
            nn.init.uniform_(self.linear.bias, -bb, bb, generator=generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.linear(x)
        return torch.sin(self.omega_0 * y) if self.activation else y


def siren_mlp(
    in_features: int,
    hidden: int,
    out_features: int,
    n_layers: int,
    *,
    first: bool,
    omega_0: float = OMEGA_0,
    last_activation: bool,
    generator: torch.Generator | None = None,
) -> nn.Sequential:
    """``n_layers`` SIREN layers in -> hidden -> ... -> out.

    ``first`` gives layer 0 the first-layer initialisation (for raw coordinates as input);
    ``last_activation=False`` makes the final layer linear (a regression output).
    """
    if n_layers < 1:
        raise ValueError("n_layers must be >= 1")
    dims = [in_features] + [hidden] * (n_layers - 1) + [out_features]
    layers = []
    for i in range(n_layers):
        last = i == n_layers - 1
        layers.append(
            SineLayer(
                dims[i],
                dims[i + 1],
                first=first and i == 0,
                omega_0=omega_0,
                activation=(not last) or last_activation,
                generator=generator,
            )
        )
    return nn.Sequential(*layers)
