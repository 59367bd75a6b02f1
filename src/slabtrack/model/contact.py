"""Wheel–rail contact: nonlinear Hertz law (Zhai 2020; docs/theory.md §4).

F = C_H [δ]_+^{3/2}, δ = z_wheel − w_rail(x_wheel) − η(x_wheel) (compression positive), with
C_H = G^{-3/2} and G from the wheel radius R (m):
conical tread G = 4.57 R^{-0.149} × 10⁻⁸ m/N^{2/3}, worn tread G = 3.86 R^{-0.115} × 10⁻⁸
(Zhai, *Vehicle–Track Coupled Dynamics*, 2020). Loss of contact (δ ≤ 0) gives F = 0.
"""

from __future__ import annotations

import numpy as np

__all__ = ["hertz_coefficient", "hertz_force", "hertz_tangent", "static_compression"]

_G = {"conical": (4.57e-8, -0.149), "worn": (3.86e-8, -0.115)}


def hertz_coefficient(radius: float, profile: str = "conical") -> float:
    """Hertz coefficient C_H (N/m^1.5) of a wheel of radius ``radius`` (m)."""
    a, b = _G[profile]
    return float((a * radius**b) ** -1.5)


def hertz_force(delta, C_H: float):
    """Contact force (N) for compression ``delta`` (m)."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    return C_H * d**1.5


def hertz_tangent(delta, C_H: float):
    """dF/dδ (N/m)."""
    d = np.maximum(np.asarray(delta, dtype=float), 0.0)
    return 1.5 * C_H * np.sqrt(d)


def static_compression(load: float, C_H: float) -> float:
    """Compression δ0 (m) carrying ``load`` (N): (P/C_H)^{2/3}."""
    return float((load / C_H) ** (2.0 / 3.0))
