"""Hermite cubic beam elements and Winkler layers: element matrices and shape functions.

Element of length L with local coordinate ξ = (x − x_i)/L ∈ [0, 1] and DOFs
[w_i, θ_i, w_j, θ_j] (θ = dw/dx). All functions are pure and return numpy arrays.

References: Przemieniecki, *Theory of Matrix Structural Analysis* (1968), ch. 5; docs/theory.md §2.2.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "beam_stiffness",
    "consistent_mass",
    "winkler_layer",
    "shape_functions",
    "shape_second_derivative",
]


def beam_stiffness(EI: float, L: float) -> np.ndarray:
    """Euler–Bernoulli bending stiffness matrix (4×4) of one element, EI in N m², L in m."""
    return (EI / L**3) * np.array(
        [
            [12.0, 6 * L, -12.0, 6 * L],
            [6 * L, 4 * L * L, -6 * L, 2 * L * L],
            [-12.0, -6 * L, 12.0, -6 * L],
            [6 * L, 2 * L * L, -6 * L, 4 * L * L],
        ]
    )


def _cubic_pattern(L: float) -> np.ndarray:
    return np.array(
        [
            [156.0, 22 * L, 54.0, -13 * L],
            [22 * L, 4 * L * L, 13 * L, -3 * L * L],
            [54.0, 13 * L, 156.0, -22 * L],
            [-13 * L, -3 * L * L, -22 * L, 4 * L * L],
        ]
    )


def consistent_mass(m: float, L: float) -> np.ndarray:
    """Consistent mass matrix (4×4) for mass per length ``m`` (kg/m): ∫ m NᵀN dx."""
    return (m * L / 420.0) * _cubic_pattern(L)


def winkler_layer(k: float, L: float) -> np.ndarray:
    """Consistent matrix (4×4) of a continuous spring (or dashpot) layer of modulus ``k``.

    ∫ k NᵀN dx: the same pattern as the consistent mass; ``k`` in N/m² (stiffness) or
    N s/m² (damping).
    """
    return (k * L / 420.0) * _cubic_pattern(L)


def shape_functions(xi, L: float) -> np.ndarray:
    """Hermite shape functions N(ξ) (…, 4): w(ξ) = N · [w_i, θ_i, w_j, θ_j]."""
    xi = np.asarray(xi, dtype=float)
    return np.stack(
        [
            1 - 3 * xi**2 + 2 * xi**3,
            L * (xi - 2 * xi**2 + xi**3),
            3 * xi**2 - 2 * xi**3,
            L * (xi**3 - xi**2),
        ],
        axis=-1,
    )


def shape_second_derivative(xi, L: float) -> np.ndarray:
    """d²N/dx² (…, 4) in 1/m² (rotation columns 1/m): w''(ξ) = B · [w_i, θ_i, w_j, θ_j]."""
    xi = np.asarray(xi, dtype=float)
    return np.stack(
        [(-6 + 12 * xi) / L**2, (-4 + 6 * xi) / L, (6 - 12 * xi) / L**2, (-2 + 6 * xi) / L],
        axis=-1,
    )
