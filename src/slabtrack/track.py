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

from . import fem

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


def _element_dofs(n_elements: int) -> tuple[np.ndarray, np.ndarray]:
    e = np.arange(n_elements)[:, None]
    rail = 4 * e + np.array([0, 1, 4, 5])
    slab = 4 * e + np.array([2, 3, 6, 7])
    return rail, slab


def _scatter(band: np.ndarray, rows: np.ndarray, cols: np.ndarray, blocks: np.ndarray) -> None:
    """Add element blocks (n_el, 4, 4) at (rows × cols) into the full band."""
    r = np.broadcast_to(rows[:, :, None], blocks.shape)
    c = np.broadcast_to(cols[:, None, :], blocks.shape)
    np.add.at(band, (r.ravel(), (HALF_BAND + c - r).ravel()), blocks.ravel())


def assemble(mesh: Mesh, props: TrackProperties) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass, damping and stiffness matrices of the track in full band storage.

    Returns
    -------
    M, C, K : ndarray (n_dof, 15)
        ``band[i, 7 + j - i] = A[i, j]``.
    """
    n, h = mesh.n_elements, mesh.element_length
    rail, slab = _element_dofs(n)
    shape = (mesh.n_dof, 2 * HALF_BAND + 1)
    M, C, K = np.zeros(shape), np.zeros(shape), np.zeros(shape)
    unit = fem.winkler_layer(1.0, h)  # pattern of a unit layer
    ones = np.ones(n)

    def blocks(scale):
        return np.asarray(scale, dtype=float)[:, None, None] * unit

    _scatter(M, rail, rail, blocks(ones * props.rail_mass))
    _scatter(M, slab, slab, blocks(ones * props.slab_mass))
    _scatter(K, rail, rail, np.broadcast_to(fem.beam_stiffness(props.rail_EI, h), (n, 4, 4)))
    _scatter(K, slab, slab, np.broadcast_to(fem.beam_stiffness(props.slab_EI, h), (n, 4, 4)))
    for band, pad, bed in ((K, props.k_pad, props.k_bed), (C, ones * props.c_pad, ones * props.c_bed)):
        P = blocks(pad)
        _scatter(band, rail, rail, P)
        _scatter(band, slab, slab, P)
        _scatter(band, rail, slab, -P)
        _scatter(band, slab, rail, -P)
        _scatter(band, slab, slab, blocks(bed))
    return M, C, K


def band_to_lower(band: np.ndarray) -> np.ndarray:
    """Full band (n, 15) → LAPACK lower band storage (8, n): ``ab[d, j] = A[j + d, j]``."""
    n = band.shape[0]
    ab = np.zeros((HALF_BAND + 1, n))
    for d in range(HALF_BAND + 1):
        ab[d, : n - d] = band[d:, HALF_BAND - d]
    return ab


def band_matvec(band: np.ndarray, x: np.ndarray) -> np.ndarray:
    """y = A x for a full band matrix (reference helper for tests and set-up; not the hot loop)."""
    n = band.shape[0]
    y = np.zeros_like(x, dtype=float)
    for k in range(-HALF_BAND, HALF_BAND + 1):
        lo, hi = max(0, -k), min(n, n - k)
        y[lo:hi] += band[lo:hi, HALF_BAND + k] * x[lo + k : hi + k]
    return y
