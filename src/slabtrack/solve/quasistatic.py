"""Quasi-static companion model: the static response of a realisation to the moving static loads.

For one realisation of the track (its bed modulus k2 and pad modulus k1 per element) the
quasi-static response is the static FE solution ``K u = Σ_j P_j N(x_j)`` with the vehicle's
static wheel loads ``P_j`` (:attr:`slabtrack.solve.solver.Model.static_wheel_loads`) at the wheel
positions of the passage, taken at every position of the passage. Its maxima are the
quasi-static counterparts of the dynamic per-sample summaries (``obs_*`` and ``max_*``,
:data:`slabtrack.solve.results.SUMMARY_UNITS`), the cheap, highly correlated model of the
multi-fidelity estimators (:mod:`slabtrack.stats.multifidelity`, docs/theory.md §13).

Method (docs/theory.md §13.1):

* K is symmetric positive definite and banded: one banded Cholesky factorisation per
  realisation (compiled, :func:`_band_cholesky`), many right-hand sides per solve.
* Observation points: one *influence line* per quantity, ``g = K⁻¹ c`` with ``c`` the output
  operator of the dynamic kernel (:func:`slabtrack.solve.solver._point_operator`: w from the Hermite
  shape functions, M = −EI w'' averaged over the two elements at a node). The response to the
  vehicle at leading-wheel position p is ``Σ_j P_j N(ξ_j(p)) · g[dofs of element e_j(p)]``,
  exact for any p (Maxwell–Betti), evaluated at every candidate position.
* Zone maxima (over the nodes of the measured zone and over the passage): vehicle fields
  ``K⁻¹ F(p)`` on a coarse grid of positions rank the nodes; at the best few nodes per
  quantity the exact influence lines are evaluated at every candidate position.
* Candidate positions: every position at which some wheel is on a node or at a quarter of an
  element (the kinks of the moment influence lines are at the nodes), plus the ends of the
  passage. The dynamic kernel samples the same interval every ``v dt``.

The model uses the *static* wheel loads: irregularity and vehicle dynamics are absent, so a
configuration whose only random input is the irregularity has a constant companion.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit

from ..model import fem
from ..base.errors import SimulationError
from ..model.track import HALF_BAND, assemble, TrackProperties

__all__ = ["Companion", "COMPANION_OF", "companion_summaries", "QS_PREFIX"]

#: Prefix of the companion summaries in a Monte Carlo store (``qs_obs_rail_displacement``, …).
QS_PREFIX = "qs_"

#: Dynamic summary → index (quantity, kind) of its quasi-static counterpart.
COMPANION_OF = {
    "obs_rail_displacement": ("obs", 0), "obs_slab_displacement": ("obs", 1),
    "obs_rail_moment": ("obs", 2), "obs_slab_moment": ("obs", 3),
    "max_rail_displacement": ("max", 0), "max_slab_displacement": ("max", 1),
    "max_rail_moment": ("max", 2), "max_slab_moment": ("max", 3),
}
# The hogging minima (min_*_moment) have no companion: their node-wise extremes vary too
# sharply with the load position for the coarse ranking (a 1 % miss was found), and an exact
# envelope costs one solve per position.

_COARSE_SPACING = 2  # elements between the leading-wheel positions of the zone ranking
_N_CANDIDATES = 5    # nodes per zone quantity whose influence lines are evaluated exactly


@njit(cache=True)
def _band_cholesky(ab):
    """In-place lower banded Cholesky factor (LAPACK storage ``ab[d, j] = A[j+d, j]``).
    Returns False if the matrix is not positive definite."""
    kd = ab.shape[0] - 1
    n = ab.shape[1]
    for j in range(n):
        s = ab[0, j]
        for k in range(1, min(kd, j) + 1):
            s -= ab[k, j - k] * ab[k, j - k]
        if not s > 0.0:
            return False
        d = np.sqrt(s)
        ab[0, j] = d
        for i in range(1, min(kd, n - 1 - j) + 1):
            s = ab[i, j]
            for k in range(1, kd - i + 1):
                if k > j:
                    break
                s -= ab[i + k, j - k] * ab[k, j - k]
            ab[i, j] = s / d
    return True


@njit(cache=True)
def _band_solve_many(ab, X):
    """Solve ``L Lᵀ X = X`` in place for many right-hand sides X (n, R)."""
    kd = ab.shape[0] - 1
    n, R = X.shape
    for j in range(n):
        for k in range(1, min(kd, j) + 1):
            c = ab[k, j - k]
            for r in range(R):
                X[j, r] -= c * X[j - k, r]
        inv = 1.0 / ab[0, j]
        for r in range(R):
            X[j, r] *= inv
    for j in range(n - 1, -1, -1):
        for k in range(1, min(kd, n - 1 - j) + 1):
            c = ab[k, j]
            for r in range(R):
                X[j, r] -= c * X[j + k, r]
        inv = 1.0 / ab[0, j]
        for r in range(R):
            X[j, r] *= inv


@njit(cache=True)
def _line_max(g, pos_e, pos_N, rows):
    """max over the positions ``rows`` of Σ_j N_j · g[4 e_j + (0, 1, 4, 5)]."""
    vmax = -np.inf
    nw = pos_e.shape[1]
    for r in rows:
        acc = 0.0
        for j in range(nw):
            b = 4 * pos_e[r, j]
            acc += (pos_N[r, j, 0] * g[b] + pos_N[r, j, 1] * g[b + 1]
                    + pos_N[r, j, 2] * g[b + 4] + pos_N[r, j, 3] * g[b + 5])
        vmax = max(vmax, acc)
    return vmax


def _lower_pattern(mesh, pad: bool) -> sp.csr_matrix:
    """Sparse map from per-element modulus (n_el,) to LAPACK lower band storage (8·n_dof,)
    of the pad layer (``pad``) or the bed layer."""
    n_el, h, n = mesh.n_elements, mesh.element_length, mesh.n_dof
    unit = fem.winkler_layer(1.0, h)
    e = np.arange(n_el)[:, None]
    rail = 4 * e + np.array([0, 1, 4, 5])
    slab = 4 * e + np.array([2, 3, 6, 7])
    pairs = [(rail, rail, 1.0), (slab, slab, 1.0), (rail, slab, -1.0), (slab, rail, -1.0)] if pad else [(slab, slab, 1.0)]
    rows, cols, vals = [], [], []
    for r_, c_, sgn in pairs:
        R = np.broadcast_to(r_[:, :, None], (n_el, 4, 4))
        C = np.broadcast_to(c_[:, None, :], (n_el, 4, 4))
        V = np.broadcast_to(sgn * unit, (n_el, 4, 4))
        E = np.broadcast_to(e[:, :, None], (n_el, 4, 4))
        low = R >= C
        rows.append(((R - C) * n + C)[low])
        cols.append(E[low])
        vals.append(V[low])
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=((HALF_BAND + 1) * n, n_el))


def _node_moment_operator(mesh, node: int, beam: int, EI: float) -> tuple[np.ndarray, np.ndarray]:
    """DOFs and coefficients of the nodal moment of the dynamic kernel's envelopes
    (:func:`slabtrack.solve.kernel._node_moment`): the mean of the adjacent elements' −EI w''."""
    h = mesh.element_length
    b = 4 * node + beam
    last = mesh.n_nodes - 1
    if node == 0:
        return np.array([b, b + 1, b + 4, b + 5]), -EI * np.array([-6.0, -4.0 * h, 6.0, -2.0 * h]) / h**2
    if node == last:
        return np.array([b - 4, b - 3, b, b + 1]), -EI * np.array([6.0, 2.0 * h, -6.0, 4.0 * h]) / h**2
    return (np.array([b - 4, b, b + 4, b - 3, b + 5]),
            -EI * np.array([6.0, -12.0, 6.0, 2.0 * h, -2.0 * h]) / (2.0 * h * h))


class Companion:
    """Quasi-static companion of a :class:`slabtrack.solve.solver.Model` (realisation-independent parts).

    Parameters
    ----------
    model : slabtrack.solve.solver.Model
        The dynamic model; its mesh, layers, observation points, measured zone, wheel
        offsets, static wheel loads and passage (``x0``, ``speed``, ``dt``, ``n_steps``).
    """

    def __init__(self, model):
        self.model = model
        mesh = model.mesh
        h, n = mesh.element_length, mesh.n_dof
        self.n = n
        self.loads = np.asarray(model.static_wheel_loads, dtype=float)
        rel = model.x0 - model.x0[0]
        self.rel = rel
        p_lo = float(model.x0[0])
        p_hi = float(model.x0[0] + model.speed * model.dt * model.n_steps)
        nodes = mesh.nodes
        cand = [np.array([p_lo, p_hi])]
        for r in rel:
            for s in range(4):
                cand.append(nodes - r + 0.25 * s * h)
        pos = np.concatenate(cand)
        pos = pos[(pos >= p_lo - 1e-12) & (pos <= p_hi + 1e-12)]
        pos = np.unique(np.round(pos, 9))
        self.positions = pos  # leading-wheel positions (n_pos,), m
        npos, nw = pos.size, rel.size
        self.pos_e = np.zeros((npos, nw), dtype=np.int64)
        self.pos_N = np.zeros((npos, nw, 4))
        for j in range(nw):
            x = pos + rel[j]
            t = (x - mesh.x_left) / h
            e = np.clip(np.floor(t), 0, mesh.n_elements - 1).astype(np.int64)
            self.pos_e[:, j] = e
            self.pos_N[:, j] = self.loads[j] * fem.shape_functions(t - e, h)
        # sparse load matrix A (n_pos, n_dof): row p = Σ_j P_j N(x_j(p)) on rail DOFs
        dofs = 4 * self.pos_e[:, :, None] + np.array([0, 1, 4, 5])
        self.A = sp.csr_matrix((self.pos_N.ravel(), (np.repeat(np.arange(npos), nw * 4), dofs.ravel())),
                               shape=(npos, n))
        step = _COARSE_SPACING * h
        coarse = np.arange(p_lo, p_hi + 1e-9, step)
        self.coarse_rows = np.unique(np.searchsorted(pos, coarse - 1e-9).clip(0, npos - 1))
        self.A_coarse_T = np.ascontiguousarray(self.A[self.coarse_rows].toarray().T)
        # stiffness pieces in LAPACK lower storage: fixed beams + pad pattern k1 + bed pattern k2
        # (the beams' part: K of unit layers minus the unit-layer patterns)
        self.pad_map = _lower_pattern(mesh, pad=True)
        self.bed_map = _lower_pattern(mesh, pad=False)
        ones = np.ones(mesh.n_elements)
        props = TrackProperties(model.props.rail_EI, model.props.rail_mass, model.props.slab_EI,
                                model.props.slab_mass, ones, 0.0, ones, 0.0)
        K1 = assemble(mesh, props)[2]
        self.K0_low = np.zeros((HALF_BAND + 1, n))
        for d in range(HALF_BAND + 1):
            self.K0_low[d, : n - d] = K1[d:, HALF_BAND - d]
        self.K0_low -= (self.pad_map @ ones + self.bed_map @ ones).reshape(HALF_BAND + 1, n)
        # observation operators (same as the dynamic kernel's)
        n_obs = model.obs_x.size
        Cobs = np.zeros((n, 4 * n_obs))
        for o in range(n_obs):
            for q in range(4):
                np.add.at(Cobs[:, 4 * o + q], model.obs_idx[o, q], model.obs_coef[o, q])
        self.C_obs = Cobs
        self.n_obs = n_obs
        # zone operators (4 quantities × zone nodes)
        zn = model.zone_nodes
        self.zone_nodes = zn
        EI = {0: model.props.rail_EI, 2: model.props.slab_EI}
        rows, cols, vals = [], [], []
        for q, (beam, kind) in enumerate(((0, "w"), (2, "w"), (0, "M"), (2, "M"))):
            for kz, node in enumerate(zn):
                if kind == "w":
                    idx, cf = np.array([4 * node + beam]), np.array([1.0])
                else:
                    idx, cf = _node_moment_operator(mesh, int(node), beam, EI[beam])
                rows.append(np.full(idx.size, q * zn.size + kz))
                cols.append(idx)
                vals.append(cf)
        self.Z = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                               shape=(4 * zn.size, n))
        self._all_rows = np.arange(npos, dtype=np.int64)

    def stiffness_lower(self, k_bed: np.ndarray, k_pad: np.ndarray | None) -> np.ndarray:
        """K of S realisations in LAPACK lower band storage, shape (S, 8, n_dof)."""
        k_bed = np.atleast_2d(np.asarray(k_bed, float))
        S = k_bed.shape[0]
        k_pad = np.broadcast_to(self.model.props.k_pad if k_pad is None else np.asarray(k_pad, float),
                                k_bed.shape)
        flat = (self.bed_map @ k_bed.T + self.pad_map @ np.ascontiguousarray(k_pad).T).T
        return flat.reshape(S, HALF_BAND + 1, self.n) + self.K0_low

    def evaluate(self, k_bed: np.ndarray, k_pad: np.ndarray | None = None, zone: bool = True) -> dict[str, np.ndarray]:
        """Quasi-static summaries of S realisations.

        Parameters
        ----------
        k_bed : ndarray (S, n_el)
            Bed modulus per element, N/m².
        k_pad : ndarray (S, n_el), optional
            Pad modulus per element, N/m² (default the configured constant).
        zone : bool
            Also the zone maxima ``max_*`` (about 10× the cost of the ``obs_*``).

        Returns
        -------
        dict of str to ndarray (S,)
            Keys of :data:`COMPANION_OF` (``obs_*`` at the first observation point), without
            the prefix, in the units of :data:`slabtrack.solve.results.SUMMARY_UNITS` (m, N m).
        """
        ab_all = self.stiffness_lower(k_bed, k_pad)
        S = ab_all.shape[0]
        names = [k for k, (kind, _) in COMPANION_OF.items() if zone or kind == "obs"]
        out = {k: np.full(S, np.nan) for k in names}
        nq = self.C_obs.shape[1]
        G = np.empty((S, self.n, nq))
        for s in range(S):
            ab = ab_all[s]
            if not _band_cholesky(ab):
                raise SimulationError("track matrix is not positive definite (check stiffness values)")
            g = self.C_obs.copy()
            _band_solve_many(ab, g)
            G[s] = g
            if zone:
                self._zone(ab, s, out)
        vals = self.A @ G.transpose(1, 0, 2).reshape(self.n, S * nq)  # (n_pos, S * nq)
        vmax = vals.max(axis=0).reshape(S, nq)
        for k, (kind, q) in COMPANION_OF.items():
            if kind == "obs":
                out[k] = vmax[:, q]  # first observation point
        return out

    def _zone(self, ab: np.ndarray, s: int, out: dict) -> None:
        nz = self.zone_nodes.size
        U = self.A_coarse_T.copy()
        _band_solve_many(ab, U)
        Zu = (self.Z @ U).reshape(4, nz, -1)
        ranked = Zu.max(axis=2)
        for k, (kind, q) in COMPANION_OF.items():
            if kind == "obs":
                continue
            cand = np.argsort(ranked[q])[::-1][:_N_CANDIDATES]
            rows = q * nz + cand
            g = np.ascontiguousarray(self.Z[rows].toarray().T)
            _band_solve_many(ab, g)
            best = -np.inf
            for c in range(cand.size):
                best = max(best, _line_max(np.ascontiguousarray(g[:, c]), self.pos_e, self.pos_N, self._all_rows))
            out[k][s] = best


def companion_summaries(model, k_bed, k_pad=None, zone: bool = True) -> dict[str, np.ndarray]:
    """Quasi-static summaries of S realisations of ``model``; see :meth:`Companion.evaluate`."""
    return Companion(model).evaluate(k_bed, k_pad, zone=zone)
