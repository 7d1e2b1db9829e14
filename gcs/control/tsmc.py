"""Terminal sliding mode control law shared by the position and attitude loops.

Surface (eqs. 14, 22): s = e2 + sigma(e1). The paper's sigma(e) = alpha |e|^beta sign(e) has a
derivative that is singular at e = 0; we use the smooth surface
  sigma(e) = alpha e (e^2 + eps^2)^((beta - 1) / 2),
equal to the paper's for |e| >> eps, and its exact derivative in the feed-forward.
Reaching law: ds/dt = -k1 s - k2 sat(s) (eq. 16 sat), which gives the second-derivative command
  e1'' = -dsigma/de1 * e2 - k1 s - k2 sat(s).
Element-wise: errors may be floats (one axis of one vehicle) or arrays of any shape (see `numerics`).
"""
from __future__ import annotations

from dataclasses import dataclass

from .numerics import Num, ns


@dataclass(frozen=True)
class TsmcGains:
    alpha: float = 2.0
    beta: float = 0.5
    k1: float = 5.0
    k2: float = 0.5
    eps: float = 3e-2

    def __post_init__(self) -> None:
        if not self.alpha > 0:
            raise ValueError(f"tsmc alpha must be > 0, got {self.alpha}")
        if not 0 < self.beta < 1:
            raise ValueError(f"tsmc beta must be in (0, 1), got {self.beta}")
        if not (self.k1 > 0 and self.k2 >= 0):
            raise ValueError(f"tsmc gains need k1 > 0 and k2 >= 0, got k1={self.k1}, k2={self.k2}")
        if not self.eps > 0:
            raise ValueError(f"tsmc eps must be > 0, got {self.eps}")


def sat(x: Num) -> Num:
    """eq. 16: sign(x) for |x| > 1, else x."""
    return ns(x).clip(x, -1.0, 1.0)


def surface(e1: Num, e2: Num, g: TsmcGains) -> tuple[Num, Num]:
    """Sliding variable s (eqs. 14, 22, smoothed) and dsigma/de1."""
    e1sq = e1 * e1
    eps2 = g.eps * g.eps
    r2 = e1sq + eps2
    base = g.alpha * r2 ** ((g.beta - 1.0) / 2.0)
    dsigma = base * (g.beta * e1sq + eps2) / r2
    return e2 + e1 * base, dsigma


def tsmc_command(e1: Num, e2: Num, g: TsmcGains) -> Num:
    """The error acceleration e1'' that enforces ds/dt = -k1 s - k2 sat(s) (eqs. 15, 23)."""
    s, dsigma = surface(e1, e2, g)
    return -dsigma * e2 - g.k1 * s - g.k2 * sat(s)


# The float laws of this module, as `simvehicle.compiled` compiles them.
FLOAT_LAWS = (sat, surface, tsmc_command)
