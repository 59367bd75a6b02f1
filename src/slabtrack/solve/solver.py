"""Model building, static equilibrium and time stepping of the coupled system.

``build_model`` turns a resolved configuration into arrays (mesh, banded track matrices,
vehicle matrices, operators for outputs). ``run_batch`` advances S realisations of the track
(per-element k1, k2 and irregularity may differ) under the same vehicle from their static
equilibria, through the compiled kernel, and returns raw arrays. ``results.py`` labels them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla

from . import kernel
from .operator import TrackOperator, build_operator
from ..config.loader import load_config, vehicle_cars
from ..config.track import track_stack
from ..model.contact import hertz_coefficient
from ..base.errors import ConfigError, SimulationError
from ..model.track import Mesh, TrackProperties, band_matvec, band_to_lower
from ..model.trackstack import TrackStack
from ..model.vehicle import MovingLoads, TrainVehicle

__all__ = ["Model", "BatchResult", "build_model", "run_batch", "static_solution"]


@dataclass(frozen=True)
class Model:
    """Everything a run needs that does not depend on the realisation."""

    cfg: dict
    mesh: Mesh
    props: TrackProperties
    M: np.ndarray
    C: np.ndarray
    vehicle: TrainVehicle | None
    loads: MovingLoads | None
    x0: np.ndarray  # initial wheel positions (m), leading first
    speed: float
    dt: float
    n_steps: int
    coef: np.ndarray  # Newmark a0..a5
    CH: float
    obs_x: np.ndarray
    obs_idx: np.ndarray
    obs_coef: np.ndarray
    zone_nodes: np.ndarray
    window: int  # column window of the nominal track (:func:`_column_window`), 0 for moving loads
    mass_factor: np.ndarray  # banded Cholesky factor of M (consistent initial accelerations)
    op: TrackOperator | None = None  # the track operator of the kernel (every track array)

    @property
    def stack(self) -> TrackStack:
        return self.op.stack

    @property
    def n_wheels(self) -> int:
        return self.x0.size

    @property
    def static_wheel_loads(self) -> np.ndarray:
        if self.vehicle is None:
            return np.asarray(self.loads.loads, dtype=float)
        return self.vehicle.static_wheel_loads

    def wheel_positions(self, times: np.ndarray) -> np.ndarray:
        return self.x0[None, :] + self.speed * np.asarray(times)[:, None]


def newmark_coefficients(dt: float, beta: float, gamma: float) -> np.ndarray:
    """a0..a5 of the displacement form of Newmark's method."""
    return np.array([1 / (beta * dt**2), gamma / (beta * dt), 1 / (beta * dt), 1 / (2 * beta) - 1,
                     gamma / beta - 1, dt / 2 * (gamma / beta - 2)])


def _config_stack(cfg: dict, n_el: int) -> TrackStack:
    """The configured track (:func:`slabtrack.config.track.track_stack`), a continuous
    connection's modulus as one value per element (N/m^2), so that the nominal track has the
    arrays a realisation replaces."""
    stack = track_stack(cfg)
    cons = tuple(c if c.discrete else replace(c, stiffness=np.broadcast_to(np.asarray(c.stiffness, dtype=float), (n_el,)).copy())
                 for c in stack.connections)
    return TrackStack(stack.beams, cons)


def _properties(stack: TrackStack, n_el: int, n_pad: int) -> TrackProperties:
    """Rail, slab and the nominal random layers of a stack (pad per element or per support)."""
    rail, slab = stack.beams[0], stack.beams[1]
    pad, bed = stack.connections[0], stack.connections[-1]
    return TrackProperties(rail.EI, rail.mass, slab.EI, slab.mass,
                           np.broadcast_to(np.asarray(pad.stiffness, float), (n_pad,)).copy(), float(np.mean(pad.damping)),
                           np.broadcast_to(np.asarray(bed.stiffness, float), (n_el,)).copy(), float(np.mean(bed.damping)))


def build_model(config, stack: TrackStack | None = None) -> Model:
    """Resolve ``config`` and build the realisation-independent parts of the model.

    Parameters
    ----------
    config : dict, path or None
        The run configuration (track, mesh, vehicle, solver, outputs).
    stack : TrackStack, optional
        The track; default the configured one (:func:`slabtrack.config.track.track_stack`:
        the double beam, or rail seats, slab segments and a base layer as configured).
        The mesh (``track.element_length``, ``track.extension``) must put a node on every
        discrete support and joint of the stack.

    Warnings about the configuration itself are given by the caller's ``load_config``; this
    re-resolution is silent, only the warnings about the run geometry come from here."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cfg = load_config(config)
    tr, veh, sol = cfg["track"], cfg["vehicle"], cfg["solver"]
    h = tr["element_length"]
    n_el = int(round((tr["length"] + 2 * tr["extension"]) / h))
    mesh = Mesh(-tr["extension"], h, n_el, (0.0, tr["length"]))
    if stack is None:
        stack = _config_stack(cfg, n_el)
    obs_x = np.asarray(cfg["output"]["observation_points"], dtype=float)
    op = build_operator(stack, mesh.x_left, h, n_el, mesh.zone, obs_x)
    props = _properties(stack, n_el, op.n_pad)
    M, C, K_nominal = op.model.M, op.model.C, op.model.K
    if veh["type"] == "ten_dof":
        cars = vehicle_cars(cfg)
        vehicle = TrainVehicle.build(cars, veh["single_rail"])
        loads = None
        rel = vehicle.wheel_offsets - vehicle.wheel_offsets[0]
        radii = {p.wheel_radius for p, _ in cars}
        if len(radii) > 1 and cfg["contact"]["coefficient"] is None:
            raise ConfigError("contact.coefficient", None, f"the cars' wheel radii differ ({', '.join(f'{r:g}' for r in sorted(radii))} m): "
                              "give one Hertz coefficient for the whole train")
        radius = cars[0][0].wheel_radius
    else:
        vehicle = None
        loads = MovingLoads(np.asarray(veh["load"], float), np.asarray(veh["load_offsets"], float))
        rel = loads.wheel_offsets
        radius = 0.46
    span = float(-rel.min())
    clear = veh["clearance"]
    start = veh["start"] if veh["start"] is not None else mesh.x_left + clear + span
    stop = veh["stop"] if veh["stop"] is not None else min(mesh.x_right - clear, mesh.zone[1] + span + clear)
    if start - span < mesh.x_left or start > mesh.x_right:
        raise ConfigError("vehicle.start", start, f"all wheels must start on the track [{mesh.x_left}, {mesh.x_right}] m")
    if stop > mesh.x_right:
        raise ConfigError("vehicle.stop", stop, f"the leading wheel must stay on the track (≤ {mesh.x_right} m)")
    if stop <= start:
        raise ConfigError("vehicle.stop", stop, f"must be beyond vehicle.start = {start:.6g} m")
    if start > mesh.zone[0] + 1e-9 or stop - span < mesh.zone[1] - 1e-9:
        warnings.warn(f"the wheels do not all pass the whole measured zone [{mesh.zone[0]:g}, {mesh.zone[1]:g}] m "
                      f"(leading wheel {start:.4g} → {stop:.4g} m, rear wheel {start - span:.4g} → {stop - span:.4g} m); "
                      + _full_pass_hint(veh, mesh, span, clear), stacklevel=2)
    speed, dt = veh["speed"], sol["dt"]
    n_steps = int(math.ceil((stop - start) / (speed * dt) - 1e-9))
    CH = cfg["contact"]["coefficient"] or hertz_coefficient(radius, cfg["contact"]["profile"])
    if vehicle is not None and not veh["single_rail"] and cfg["contact"]["coefficient"] is None:
        CH *= 2.0  # whole-track model: the two wheels of an axle act in parallel
    coef = newmark_coefficients(dt, sol["beta"], sol["gamma"])
    # the column window is taken from the nominal track, so it is the same for every realisation
    # and every grouping of realisations into batches (K̂⁻¹ columns decay with a0 M, which all share)
    window = _column_window(op, _factor(K_nominal + coef[1] * C + coef[0] * M)) if vehicle is not None else 0
    return Model(cfg, mesh, props, M, C, vehicle, loads, start + rel, speed, dt, n_steps, coef, CH,
                 obs_x, op.obs_idx, op.obs_coef, op.zone_nodes, window, _factor(M), op)


def _stiffness(model: Model, k_bed: np.ndarray, k_pad: np.ndarray) -> np.ndarray:
    """K (full band) of a realisation: bed per element, pad per element or per support."""
    return model.op.stiffness(k_bed, k_pad)


def _factor(band: np.ndarray) -> np.ndarray:
    """Lower banded Cholesky factor in LAPACK storage (hb + 1, n)."""
    try:
        return sla.cholesky_banded(band_to_lower(band), lower=True)
    except np.linalg.LinAlgError:
        raise SimulationError("track matrix is not positive definite (check stiffness and mass values)") from None


def _unit_load(model: Model, x: float) -> tuple[np.ndarray, np.ndarray]:
    e, xi = model.mesh.locate(x)
    return model.op.rail_dofs[e], model.op.rail_shape(xi)


def static_solution(model: Model, k_bed: np.ndarray, k_pad: np.ndarray, eta0: np.ndarray,
                    tol: float, K: np.ndarray | None = None, x0: np.ndarray | None = None,
                    cb: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Static equilibrium of one realisation with the wheels at their start positions (or at
    ``x0``; ``cb`` a Cholesky factor of K already at hand).

    Returns track displacements u (n_dof,), vehicle displacements z (10 per car,) (empty for
    moving loads) and wheel forces F (n_wheels,). The vehicle's weight and the Hertz springs are in
    equilibrium with the track: K u = Σ N_j F_j, K_v z = g − E F, F_j = C_H δ_j^{3/2}.
    """
    if cb is None:
        cb = _factor(_stiffness(model, k_bed, k_pad) if K is None else K)
    nw, n = model.n_wheels, model.op.n_dof
    cols = np.zeros((nw, n))
    Nmat = []
    for j, x in enumerate(model.x0 if x0 is None else x0):
        dofs, N = _unit_load(model, x)
        rhs = np.zeros(n)
        rhs[dofs] = N
        cols[j] = sla.cho_solve_banded((cb, True), rhs)
        Nmat.append((dofs, N))
    A = np.array([[cols[j][Nmat[i][0]] @ Nmat[i][1] for j in range(nw)] for i in range(nw)])
    if model.vehicle is None:
        F = model.static_wheel_loads.copy()
        return F @ cols, np.zeros(0), F
    veh, CH = model.vehicle, model.CH
    nv = veh.n_dof
    E = np.zeros((nv, nw))
    E[veh.wheel_dofs, np.arange(nw)] = 1.0
    F = veh.static_wheel_loads.copy()
    zw = A @ F + eta0 + (F / CH) ** (2 / 3)
    up = np.setdiff1d(np.arange(nv), veh.wheel_dofs)  # car bodies and bogies
    z = np.zeros(nv)
    z[veh.wheel_dofs] = zw
    z[up] = np.linalg.solve(veh.K[np.ix_(up, up)], veh.gravity[up] - veh.K[np.ix_(up, veh.wheel_dofs)] @ zw)
    for _ in range(100):
        delta = z[veh.wheel_dofs] - A @ F - eta0
        d = np.maximum(delta, 0.0)
        f, df = CH * d**1.5, 1.5 * CH * np.sqrt(d)
        R = np.concatenate([veh.K @ z + E @ F - veh.gravity, F - f])
        J = np.block([[veh.K, E], [-df[:, None] * E.T, np.eye(nw) + df[:, None] * A]])
        step = np.linalg.solve(J, -R)
        z += step[:nv]
        F += step[nv:]
        if np.max(np.abs(step[nv:])) <= tol and np.max(np.abs(R[:nv])) <= 1e-6 * veh.static_wheel_load:
            break
    else:
        raise SimulationError("static equilibrium of the vehicle on the track did not converge")
    return F @ cols, z, F


@dataclass
class BatchResult:
    """Raw arrays of S realisations advanced together (realisation index last)."""

    model: Model
    times: np.ndarray
    rec_obs: np.ndarray  # (n_rec, n_obs_q, n_obs, S): rail w, slab w, rail M, slab M (+ further beams' w, M)
    rec_F: np.ndarray  # (n_rec, nw, S)
    rec_z: np.ndarray  # (n_rec, 10 per car, S)
    rec_zdd: np.ndarray
    rec_delta: np.ndarray
    env_max: np.ndarray  # (n_env, n_zone, S): the operator's zone quantities (kernel.E_* first)
    env_min: np.ndarray
    summ: np.ndarray  # (N_SUMMARY, S)
    loss_steps: np.ndarray  # (nw, S)
    status: np.ndarray
    fail_step: np.ndarray
    fail_wheel: np.ndarray
    n_iter_max: np.ndarray
    static_F: np.ndarray  # (nw, S)
    k_bed: np.ndarray | None = None
    obs_max: np.ndarray | None = None  # (n_obs_q, n_obs, S): max over time at the observation points
    k_pad: np.ndarray | None = None

    def error_message(self, s: int) -> str:
        if self.status[s] == kernel.OK:
            return ""
        step = int(self.fail_step[s])
        t = step * self.model.dt
        j = int(self.fail_wheel[s])
        x = self.model.x0[j] + self.model.speed * t
        what = "diverged" if self.status[s] == kernel.DIVERGED else "contact iteration did not converge"
        return f"run {what} at time step {step} (t = {t:.6g} s), wheel {j + 1} at x = {x:.4g} m"


def _column_window(op: TrackOperator, cb: np.ndarray) -> int:
    """Number of DOFs around a wheel outside which columns of K̂⁻¹ are below 1e-17 of their peak."""
    n = op.n_dof
    e = op.nodes.size // 2
    d0 = int(op.rail_dofs[e, 0])
    width = 0
    for d in (0, 1):
        rhs = np.zeros(n)
        rhs[op.rail_dofs[e, d]] = 1.0
        g = np.abs(sla.cho_solve_banded((cb, True), rhs))
        big = np.nonzero(g > 1e-17 * g.max())[0]
        width = max(width, big.max() - d0, d0 - big.min())
    return int(min(n, 2 * (1.5 * width) + 16))


@dataclass
class _Start:
    """Initial state and per-realisation operators of one sample."""

    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    z: np.ndarray
    zd: np.ndarray
    zdd: np.ndarray
    F: np.ndarray
    U: np.ndarray
    P0: np.ndarray
    d0: np.ndarray
    klin: np.ndarray
    eta_w: np.ndarray
    obs0: np.ndarray  # (n_obs_q, n_obs) outputs at the observation points in the static state
    env_scale: np.ndarray  # (n_env, n_zone) layer stiffness of the force quantities


def _start(model: Model, k_bed: np.ndarray, k_pad: np.ndarray, eta_column, eta, x_steps, tol: float) -> _Start:
    a0, a1 = model.coef[0], model.coef[1]
    nv = model.vehicle.n_dof if model.vehicle is not None else 0
    eta_w, slope0 = _irregularity_at_wheels(eta, eta_column, x_steps)
    K = _stiffness(model, k_bed, k_pad)
    u, z, F = static_solution(model, k_bed, k_pad, eta_w[0], tol, K)
    cb = _factor(K + a1 * model.C + a0 * model.M)
    U = kernel.factor_arrays(cb)
    P0 = F.copy()
    d0 = (P0 / model.CH) ** (2 / 3)
    klin = 1.5 * model.CH ** (2 / 3) * P0 ** (1 / 3)
    n_obs, nq = model.obs_x.size, model.obs_idx.shape[1]
    obs0 = np.zeros((nq, n_obs))
    for o in range(n_obs):
        for qn in range(nq):
            obs0[qn, o] = model.obs_coef[o, qn] @ u[model.obs_idx[o, qn]]
    zd, zdd = np.zeros(nv), np.zeros(nv)
    if model.op.uniform_two_beam:
        v, a = convected_start(model, u)
    else:
        v, a, zd = _quasi_static_start(model, K, eta_w[0], tol)
    if nv:  # wheels start rolling on the irregular rail: ż_w = v η'(x_w)
        zd[model.vehicle.wheel_dofs] += model.speed * slope0
    return _Start(u, v, a, z, zd, zdd, F, U, P0, d0, klin, eta_w, obs0, model.op.env_scale(k_bed, k_pad))


def run_batch(model: Model, k_bed: np.ndarray, k_pad: np.ndarray | None = None,
              eta: tuple[np.ndarray, float, float] | None = None, record: bool = True,
              lanes: bool | None = None) -> BatchResult:
    """Run S realisations (each from its static equilibrium) and collect raw arrays.

    Parameters
    ----------
    model : Model
    k_bed : ndarray (S, n_el)
        Track-bed modulus per element (N/m²).
    k_pad : ndarray (S, n_el) or (S, n_supports), optional
        Rail-pad stiffness: per element (N/m²) for a continuous pad layer, per fastening (N/m)
        for discrete fastenings; default the nominal track's.
    eta : (grid (n_grid,) or (n_grid, S), x0, dx[, defects]), optional
        Rail irregularity (m, positive = dip) on a uniform grid starting at x0 (m); optional
        analytic defects (:class:`slabtrack.inputs.irregularity.Defect`) added exactly at the wheels.
    record : bool
        Keep time histories (every ``output.record_every`` steps).
    lanes : bool, optional
        Advance the realisations :data:`kernel_lanes.LANES` at a time in the lane kernel
        (default: whenever S ≥ 2). Each realisation's result is bit-identical either way.
    """
    k_bed = np.atleast_2d(np.asarray(k_bed, dtype=float))
    S, n_el = k_bed.shape
    if n_el != model.mesh.n_elements:
        raise ConfigError("bed.stiffness", f"{n_el} values", f"needs one value per element ({model.mesh.n_elements})")
    n_pad = model.op.n_pad
    k_pad = np.asarray(model.props.k_pad if k_pad is None else k_pad, float)
    if k_pad.shape[-1] != n_pad:
        what = "fastening" if model.op.pad.discrete else "element"
        raise ConfigError("pad.stiffness", f"{k_pad.shape[-1]} values", f"needs one value per {what} ({n_pad})")
    k_pad = np.broadcast_to(k_pad, (S, n_pad))
    cfg = model.cfg
    nw = model.n_wheels
    grid = None
    if eta is not None:
        grid = np.asarray(eta[0], float)
        grid = np.broadcast_to(grid.reshape(len(grid), -1), (len(grid), S))
    nv = model.vehicle.n_dof if model.vehicle is not None else 0
    P = model.static_wheel_loads
    tol = cfg["contact"]["tolerance"] * float(P.max())
    rec_every = cfg["output"]["record_every"] if record else 0
    n_rec = model.n_steps // rec_every + 1 if record else 1
    n_obs, nz = model.obs_x.size, model.zone_nodes.size
    n_oq, n_env = model.obs_idx.shape[1], len(model.op.env_names)
    out = BatchResult(
        model, model.dt * max(rec_every, 1) * np.arange(n_rec),
        np.zeros((n_rec, n_oq, n_obs, S)), np.zeros((n_rec, nw, S)), np.zeros((n_rec, nv, S)),
        np.zeros((n_rec, nv, S)), np.zeros((n_rec, nw, S)),
        np.full((n_env, nz, S), -np.inf), np.full((n_env, nz, S), np.inf),
        np.zeros((kernel.N_SUMMARY, S)), np.zeros((nw, S), np.int64), np.zeros(S, np.int64),
        np.zeros(S, np.int64), np.zeros(S, np.int64), np.zeros(S, np.int64), np.zeros((nw, S)))
    out.summ[kernel.S_FMAX], out.summ[kernel.S_FMIN] = -np.inf, np.inf
    out.k_bed = k_bed
    out.k_pad = np.array(k_pad)
    out.obs_max = np.zeros((n_oq, n_obs, S))
    ctx = _KernelContext(model, tol, rec_every)
    x_steps = model.wheel_positions(model.dt * np.arange(model.n_steps + 1))
    from .kernel_lanes import LANES

    def start(s):
        st = _start(model, k_bed[s], k_pad[s], None if grid is None else grid[:, s], eta, x_steps, tol)
        out.static_F[:, s] = st.F
        out.rec_obs[0, :, :, s] = st.obs0
        out.rec_F[0, :, s], out.rec_z[0, :, s] = st.F, st.z
        return st

    use_lanes = S >= 2 if lanes is None else bool(lanes)
    groups = [list(range(g, min(S, g + LANES))) for g in range(0, S, LANES)] if use_lanes else [[s] for s in range(S)]
    for members in groups:
        starts = {s: start(s) for s in members}
        if len(members) == 1:
            ctx.run(out, members, starts, 1)
            continue
        ctx.run(out, members, starts, LANES)
        for s in members:  # a failed lane is rerun alone for its exact failure record
            if out.status[s] != kernel.OK:
                ctx.run(out, [s], starts, 1, reset=True)
    return out


class _KernelContext:
    """The kernels' typed arguments shared by all realisations of a batch, built in one place."""

    def __init__(self, model: Model, tol: float, rec_every: int):
        self.model, self.tol, self.rec_every = model, tol, rec_every
        a0, a1 = model.coef[0], model.coef[1]
        cfg, op, mesh = model.cfg, model.op, model.mesh
        if model.vehicle is not None:
            veh = model.vehicle
            Hv = np.linalg.inv(veh.K + a1 * veh.C + a0 * veh.M)
            self.veh = kernel.VehicleOp(True, veh.M, veh.C, Hv, veh.gravity, veh.wheel_dofs.astype(np.int64))
        else:
            z = np.zeros((0, 0))
            self.veh = kernel.VehicleOp(False, z, z, z, np.zeros(0), np.zeros(0, np.int64))
        self.Hv = self.veh.Hv
        m1, m2, c1, c2 = (float(x) for x in op.stencil)
        self.op = kernel.TrackOp(int(op.solve_kind), int(op.half_band), op.prof_fwd, op.prof_bwd, int(op.rhs_kind),
                                 m1, m2, c1, c2, float(op.h), op.rnz, op.rcols, op.rM, op.rC,
                                 float(mesh.x_left), int(mesh.n_elements), op.rail_dofs, op.rail_centre,
                                 op.shape_coef, op.shape_scale, int(model.window),
                                 int(op.env_n.shape[0]), *op.env_rows(), op.obs_idx, op.obs_coef,
                                 op.zone_nodes.astype(np.int64), float(op.stack.beams[0].EI), float(op.stack.beams[1].EI))
        self.steps = kernel.Stepping(int(model.n_steps), float(model.dt), model.coef, float(cfg["solver"]["gamma"]),
                                     int(rec_every), float(cfg["solver"]["max_displacement"]))
        self.wheels = kernel.Wheels(model.x0, float(model.speed), model.static_wheel_loads.astype(float),
                                    float(mesh.zone[0]), float(mesh.zone[1]))
        self.law = kernel.ContactLaw(float(model.CH), cfg["contact"]["model"] == "linear", float(tol),
                                     int(cfg["contact"]["max_iterations"]))

    @staticmethod
    def _records(out: BatchResult, sel):
        return [np.ascontiguousarray(x[..., sel]) for x in (out.rec_obs, out.rec_F, out.rec_z, out.rec_zdd, out.rec_delta)]

    def run(self, out: BatchResult, members: list[int], starts: dict, lanes: int, reset: bool = False):
        """Up to ``lanes`` realisations through the kernel of that many lanes (a partial group is
        padded with copies of its last member, whose results are discarded); ``reset`` clears
        what an earlier lane run left of these realisations' records."""
        if lanes == 1:
            from .kernel_one import run_kernel
        else:
            from .kernel_lanes import run_kernel
        if reset:
            for x in (out.rec_obs, out.rec_F, out.rec_z, out.rec_zdd, out.rec_delta):
                x[1:, ..., members] = 0.0
        nw = self.model.n_wheels
        lane_of = members + [members[-1]] * (lanes - len(members))
        sts = [starts[s] for s in lane_of]

        def stack(name):
            return aligned(np.stack([getattr(st, name) for st in sts], axis=-1))

        state = kernel.State(*(stack(k) for k in ("u", "v", "a", "z", "zd", "zdd", "F")))
        rz = kernel.Realisation(stack("U"), stack("P0"), stack("d0"), stack("klin"), stack("eta_w"), stack("env_scale"))
        rec = [aligned(x) for x in self._records(out, lane_of)]
        env_max = aligned(np.full(out.env_max.shape[:2] + (lanes,), -np.inf))
        env_min = aligned(np.full(out.env_min.shape[:2] + (lanes,), np.inf))
        summ = np.zeros((kernel.N_SUMMARY, lanes))
        summ[kernel.S_FMAX], summ[kernel.S_FMIN] = -np.inf, np.inf
        res = kernel.Outputs(*rec, stack("obs0"), env_max, env_min, summ, np.zeros((nw, lanes), np.int64),
                             np.zeros((4, lanes), np.int64))
        run_kernel(self.steps, self.op, self.wheels, self.veh, self.law, rz, state, res)
        k = len(members)
        for full, part in zip((out.rec_obs, out.rec_F, out.rec_z, out.rec_zdd, out.rec_delta), rec):
            full[..., members] = part[..., :k]
        out.env_max[..., members], out.env_min[..., members] = env_max[..., :k], env_min[..., :k]
        out.summ[:, members] = summ[:, :k]
        out.loss_steps[:, members] = res.loss_steps[:, :k]
        out.obs_max[..., members] = res.obs_max[..., :k]
        out.status[members], out.fail_step[members], out.fail_wheel[members], out.n_iter_max[members] = res.out_int[:, :k]


def aligned(x: np.ndarray, alignment: int = 64) -> np.ndarray:
    """A C-contiguous copy of ``x`` whose data start on an ``alignment``-byte boundary.

    The lane kernel loads rows of 4 doubles (32 bytes) with SIMD instructions; numpy places
    arrays on 16-byte boundaries, where every other row straddles two cache lines, which made
    the banded solve 40 % slower (measured)."""
    x = np.asarray(x)
    buf = np.empty(x.nbytes + alignment, dtype=np.uint8)
    start = (-buf.ctypes.data) % alignment
    out = buf[start:start + x.nbytes].view(x.dtype).reshape(x.shape)
    out[...] = x
    return out


def _full_pass_hint(veh: dict, mesh, span: float, clear: float) -> str:
    """What lets every wheel pass the whole measured zone, for the warning of build_model."""
    hints = []
    if veh["start"] is not None and veh["start"] > mesh.zone[0] + 1e-9:
        hints.append(f"vehicle.start <= {mesh.zone[0]:g} m")
    if veh["stop"] is not None and veh["stop"] - span < mesh.zone[1] - 1e-9:
        hints.append(f"vehicle.stop >= {mesh.zone[1] + span:.4g} m")
    if veh["start"] is None or veh["stop"] is None:
        hints.append(f"track.extension >= {span + clear:.4g} m")
    return " and ".join(hints) + " lets them"


def _irregularity_at_wheels(eta, column, x_steps):
    """η at every wheel and time step (n_steps + 1, nw) and dη/dx at the start positions.

    The profile on its uniform grid is interpolated by a C² cubic spline, so the wheel path has
    continuous slope and curvature: a piecewise-linear profile would kick the stiff Hertz
    spring at every grid point (velocity jumps v Δη'), a spurious force many times the real one.
    Analytic defects given as ``eta[3]`` (a sequence of callables with ``slope``, e.g.
    :class:`slabtrack.inputs.irregularity.Defect`) are added exactly at the wheel positions, not
    through the spline, which would round a dip's ends where its curvature jumps.
    """
    if eta is None:
        return np.zeros(x_steps.shape), np.zeros(x_steps.shape[1])
    from scipy.interpolate import CubicSpline

    _, x0, dx = eta[:3]
    spline = CubicSpline(x0 + dx * np.arange(column.size), column)
    values, slope0 = spline(x_steps), spline(x_steps[0], 1)
    defects = eta[3] if len(eta) > 3 else ()
    if defects:
        from ..inputs.irregularity import defect_slopes_at, defects_at

        values = values + defects_at(defects, x_steps)
        slope0 = slope0 + defect_slopes_at(defects, x_steps[0])
    return np.ascontiguousarray(values), slope0


def convected_start(model: Model, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Initial track velocity and acceleration of a quasi-static moving start.

    The static deflection bowl is taken to move with the vehicle, u(x − v t), so
    ``u̇ = −v ∂u/∂x``: for the w DOFs ``−v θ``, for the θ DOFs ``−v w''`` (nodal curvature, mean
    of the adjacent elements). The acceleration follows from the equations of motion at t = 0,
    ``M a = F − K u − C u̇ = −C u̇`` (K u = F in the static state), so Newmark starts consistent.
    Without this the sudden start excites a wheel–rail transient of about ±1.5 % of the wheel load.
    Any other track than the uniform two-beam one: :func:`_convected_velocity` (per beam, joints
    and Timoshenko beams included).
    """
    if not model.op.uniform_two_beam:
        v = _convected_velocity(model.op, u, model.speed)
        return v, sla.cho_solve_banded((model.mass_factor, True), -band_matvec(model.C, v))
    h, speed = model.mesh.element_length, model.speed
    n = u.size
    w = u.reshape(-1, 4)
    curv = np.zeros((w.shape[0], 2))
    for beam in (0, 1):
        wb, tb = w[:, 2 * beam], w[:, 2 * beam + 1]
        left = (6 * wb[:-1] + 2 * h * tb[:-1] - 6 * wb[1:] + 4 * h * tb[1:]) / h**2  # element end (ξ=1)
        right = (-6 * wb[:-1] - 4 * h * tb[:-1] + 6 * wb[1:] - 2 * h * tb[1:]) / h**2  # element start (ξ=0)
        c = np.zeros(w.shape[0])
        c[1:-1] = 0.5 * (left[:-1] + right[1:])
        c[0], c[-1] = right[0], left[-1]
        curv[:, beam] = c
    v = np.zeros((w.shape[0], 4))
    v[:, 0], v[:, 1] = -speed * w[:, 1], -speed * curv[:, 0]
    v[:, 2], v[:, 3] = -speed * w[:, 3], -speed * curv[:, 1]
    v = v.ravel()
    a = sla.cho_solve_banded((model.mass_factor, True), -band_matvec(model.C, v))
    return v, a


def _quasi_static_start(model: Model, K: np.ndarray, eta0: np.ndarray, tol: float):
    """Initial velocities (track u̇ (n,), vehicle ż (nv,)) and track acceleration of the
    quasi-static moving start on a track that is not uniform along x (discrete supports,
    joints): the central difference of the static states with the wheels ``v dt / 2`` behind
    and ahead of their start (the static bowl of a discretely supported rail changes shape as
    the wheels pass the supports, so ``−v ∂u/∂x`` would start it with a kick), and
    ``M ü = −C u̇`` (K u = F in the static state)."""
    d = 0.5 * model.speed * model.dt
    cb = _factor(K)
    u_m, z_m, _ = static_solution(model, None, None, eta0, tol, x0=model.x0 - d, cb=cb)
    u_p, z_p, _ = static_solution(model, None, None, eta0, tol, x0=model.x0 + d, cb=cb)
    v = (u_p - u_m) / model.dt
    zd = (z_p - z_m) / model.dt
    a = sla.cho_solve_banded((model.mass_factor, True), -band_matvec(model.C, v))
    return v, a, zd


def _convected_velocity(op: TrackOperator, u: np.ndarray, speed: float) -> np.ndarray:
    """``u̇ = −v ∂u/∂x`` of a stack: per beam and DOF, the mean over the elements sharing the DOF
    (two at an interior node, one at a mesh end or on either side of a joint) of ``−v w'`` for a
    deflection DOF and ``−v r'`` for a rotation (Euler–Bernoulli ``r' = w''``; Timoshenko
    ``φ' = −M/EI`` from the element's end moments)."""
    from .operator import _element_dofs, _moment_rows, _phi

    h = op.h
    acc = np.zeros(op.n_dof)
    cnt = np.zeros(op.n_dof)
    for b, beam in enumerate(op.stack.beams):
        ed = _element_dofs(op.model, b)
        ue = u[ed]  # (n_el, 4)
        start, end = _moment_rows(beam, h)
        if beam.shear_stiffness is None:
            dw = (ue[:, 1], ue[:, 3])
        else:
            p = _phi(beam, h)
            c = 1.0 / (1.0 + p)
            # dN/dx of the interdependent interpolation at ξ = 0 and ξ = 1
            d0 = c * np.array([-p / h, 1.0 + 0.5 * p, p / h, -0.5 * p])
            d1 = c * np.array([-p / h, -0.5 * p, p / h, 1.0 + 0.5 * p])
            dw = (ue @ d0, ue @ d1)
        dr = (-(ue @ start) / beam.EI, -(ue @ end) / beam.EI)
        for side, (cw, cr) in enumerate(zip(dw, dr)):
            iw, ir = ed[:, 2 * side], ed[:, 2 * side + 1]
            np.add.at(acc, iw, -speed * cw)
            np.add.at(acc, ir, -speed * cr)
            np.add.at(cnt, iw, 1.0)
            np.add.at(cnt, ir, 1.0)
    return acc / np.maximum(cnt, 1.0)
