"""The double-beam slab track: mesh, per-element layer properties and banded assembly.

Rail and slab are Euler–Bernoulli beams on one uniform mesh of Hermite cubic elements. The
rail-pad layer (k1, c1) couples rail and slab; the track bed (k2, c2) supports the slab on a
rigid base. Both layers are continuous and enter through consistent element matrices.
k1 and k2 may vary per element (arrays), which is how random stiffness enters.

DOFs are numbered node by node, ``[w_rail, θ_rail, w_slab, θ_slab]`` for node k at
``4k … 4k+3``, so every matrix is banded with half-bandwidth 7. Matrices are stored in a full
band layout ``band[i, 7 + j - i] = A[i, j]`` (shape ``(ndof, 15)``).
Track coordinate: x = 0 at the start of the measured zone, the mesh spans
``[-extension, length + extension]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["HALF_BAND", "Mesh", "TrackProperties", "assemble", "band_to_lower", "band_matvec"]

HALF_BAND = 7
RAIL_W, RAIL_T, SLAB_W, SLAB_T = 0, 1, 2, 3


@dataclass(frozen=True)
class Mesh:
    """Uniform mesh of the track.

    Attributes
    ----------
    x_left : float
        Coordinate of the left end of the mesh (m), ``-extension``.
    element_length : float
        h (m).
    n_elements : int
    zone : tuple of float
        (start, end) of the measured zone (m), (0, length).
    """

    x_left: float
    element_length: float
    n_elements: int
    zone: tuple[float, float]

    @property
    def n_nodes(self) -> int:
        return self.n_elements + 1

    @property
    def n_dof(self) -> int:
        return 4 * self.n_nodes

    @property
    def nodes(self) -> np.ndarray:
        return self.x_left + self.element_length * np.arange(self.n_nodes)

    @property
    def edges(self) -> np.ndarray:
        """Element edges (m), same as the nodes."""
        return self.nodes

    @property
    def centres(self) -> np.ndarray:
        return self.nodes[:-1] + 0.5 * self.element_length

    @property
    def x_right(self) -> float:
        return self.x_left + self.element_length * self.n_elements

    def zone_nodes(self) -> np.ndarray:
        """Indices of the nodes inside the measured zone (ends included)."""
        x = self.nodes
        tol = 1e-9 * self.element_length
        return np.nonzero((x >= self.zone[0] - tol) & (x <= self.zone[1] + tol))[0]

    def locate(self, x: float) -> tuple[int, float]:
        """Element index and local coordinate ξ ∈ [0, 1] of position ``x`` (m)."""
        t = (x - self.x_left) / self.element_length
        e = int(min(max(np.floor(t), 0), self.n_elements - 1))
        return e, float(t - e)


@dataclass(frozen=True)
class TrackProperties:
    """Beam and layer properties (SI). ``k_pad`` and ``k_bed`` are per element (n_elements,)."""

    rail_EI: float
    rail_mass: float
    slab_EI: float
    slab_mass: float
    k_pad: np.ndarray
    c_pad: float
    k_bed: np.ndarray
    c_bed: float


def assemble(mesh: Mesh, props: TrackProperties) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices of the track in full band storage.

    The double beam is the two-beam stack of :mod:`slabtrack.model.trackstack` (rail and slab,
    Euler–Bernoulli, continuous pad and bed layers): one assembly for every track, and the
    same DOF order, so the band layout below holds.

    Returns
    -------
    M, C, K : ndarray (n_dof, 15)
        ``band[i, 7 + j - i] = A[i, j]``.
    """
    from .trackstack import Beam, Connection, TrackStack, build_stack

    stack = TrackStack((Beam("rail", props.rail_EI, props.rail_mass), Beam("slab", props.slab_EI, props.slab_mass)),
                       (Connection(props.k_pad, props.c_pad), Connection(props.k_bed, props.c_bed)))
    model = build_stack(stack, mesh.x_left, mesh.element_length, mesh.n_elements)
    assert model.half_band == HALF_BAND
    return model.M, model.C, model.K


def band_to_lower(band: np.ndarray) -> np.ndarray:
    """Full band (n, 2 hb + 1) → LAPACK lower band storage (hb + 1, n): ``ab[d, j] = A[j + d, j]``
    (hb from the width; 7 for the double beam)."""
    n, w = band.shape
    hb = (w - 1) // 2
    ab = np.zeros((hb + 1, n))
    for d in range(hb + 1):
        ab[d, : n - d] = band[d:, hb - d]
    return ab


def band_matvec(band: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = A x for a full band matrix (reference helper for tests and set-up; not the hot loop)."""
    n, w = band.shape
    hb = (w - 1) // 2
    y = np.zeros_like(x, dtype=float)
    for k in range(-hb, hb + 1):
        lo, hi = max(0, -k), min(n, n - k)
        y[lo:hi] += band[lo:hi, hb + k] * x[lo + k : hi + k]
    return y
