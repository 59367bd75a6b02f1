"""The compiled time-step loop (numba): Newmark average acceleration for the coupled
vehicle–track system, one realisation per call.

Per step (derivation in docs/theory.md):

1. Newmark predictors and the track right-hand side ``r = M p + C q``. M and C are built from
   one 1-D operator W (the consistent ∫NᵀN pattern, identical for mass, pad and bed layers) on
   a uniform mesh, so ``r_rail = W y_rail``, ``r_slab = W y_slab`` with
   ``y_rail = m1 p_r + c1 (q_r − q_s)``, ``y_slab = m2 p_s − c1 (q_r − q_s) + c2 q_s``:
   a 6-point stencil per DOF instead of a 15-wide band product.
2. Free response of the vehicle ``z* = Ĥ (g + M_v p_v + C_v q_v)``, ``Ĥ = K̂_v⁻¹``, and of the rail
   at the wheels ``w*_j = N_jᵀ K̂⁻¹ r`` from cached columns ``K̂⁻¹ e_d`` of the rail DOFs of each
   wheel's element (solved once when a wheel reaches a node, dotted over a window outside
   which they are below 1e-17 of their peak).
3. Contact: Newton on the wheel forces with the exact compliance ``A_ij = N_iᵀ K̂⁻¹ N_j`` plus
   the vehicle's ``B = Ĥ_ww``: ``F = C_H [z*_w − B F − w* − A F − η]_+^{3/2}``.
4. One banded Cholesky solve ``K̂ u' = r + Σ_j N_j F_j``; vehicle ``z' = z* − Ĥ_w F``.
5. Newmark updates; the contact residual is re-evaluated from the final state; records,
   envelopes over the measured zone, scalar summaries, divergence check.

``K̂ = K + a1 C + a0 M`` is factorised once per realisation, outside (LAPACK ``pbtrf``);
:func:`factor_arrays` turns the Cholesky factor into the L D Lᵀ form of :func:`band_solve`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

HB = 7  # half bandwidth


@intrinsic
def fma(typingctx, x, y, z):
    """x·y + z rounded once (LLVM ``llvm.fma.f64``; one instruction on any x86-64 with FMA3,
    AArch64, POWER). Used explicitly, and identically in the scalar and the lane kernels, where
    the latency of a separate multiply and add is on the critical path."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen

OK, DIVERGED, NO_CONVERGENCE = 0, 1, 2

# per-run scalar summaries summ[k]
S_FMAX, S_FMIN, S_FSUM, S_FSQ, S_FCOUNT, S_LOSS, S_ACC_MAX, S_ACC_SQ, S_ACC_COUNT, S_RES = range(10)
N_SUMMARY = 10
# envelope quantities env[q, node]
E_RAIL_W, E_SLAB_W, E_RAIL_M, E_SLAB_M, E_PAD_F, E_BED_F = range(6)
N_ENV = 6


@njit(cache=True)
def band_solve(U, b, x):
    """Solve K̂ x = b with the factor K̂ = L D Lᵀ (L unit lower triangular, half-bandwidth 7).

    ``U[8 (j + 7) + k] = −L[j+k, j]`` (k = 1..7, zero beyond the matrix) and
    ``U[8 (j + 7)] = 1 / D_j``; the first seven rows of U are zero (padding, so the forward
    sweep needs no bounds). Forward ``z_i = b_i − Σ_k L[i, i−k] z_{i−k}`` reads the factor
    along its diagonals, backward ``x_j = z_j / D_j − Σ_k L[j+k, j] x_{j+k}`` along its rows:
    one array serves both sweeps. The last seven unknowns are kept in registers (a sliding
    window) and each term is one fused multiply–add, so the chain of dependent operations per
    row is a single FMA.
    """
    nn = b.shape[0] // 4
    x1 = x2 = x3 = x4 = x5 = x6 = x7 = 0.0
    for m in range(nn):
        # row 4m + q couples back to node m − 1 only: q + 4 terms (the factor is exactly zero
        # outside this profile, so the other terms are skipped)
        i = 4 * m
        o = 8 * i  # U[o + 8 (7 − k) + k] = −L[i, i − k]
        xi = fma(U[o + 49], x1, fma(U[o + 42], x2, fma(U[o + 35], x3, fma(U[o + 28], x4, b[i]))))
        x[i] = xi
        x7, x6, x5, x4, x3, x2, x1 = x6, x5, x4, x3, x2, x1, xi
        i += 1
        o += 8
        xi = fma(U[o + 49], x1, fma(U[o + 42], x2, fma(U[o + 35], x3, fma(U[o + 28], x4, fma(U[o + 21], x5, b[i])))))
        x[i] = xi
        x7, x6, x5, x4, x3, x2, x1 = x6, x5, x4, x3, x2, x1, xi
        i += 1
        o += 8
        xi = fma(U[o + 49], x1, fma(U[o + 42], x2, fma(U[o + 35], x3, fma(U[o + 28], x4, fma(
            U[o + 21], x5, fma(U[o + 14], x6, b[i]))))))
        x[i] = xi
        x7, x6, x5, x4, x3, x2, x1 = x6, x5, x4, x3, x2, x1, xi
        i += 1
        o += 8
        xi = fma(U[o + 49], x1, fma(U[o + 42], x2, fma(U[o + 35], x3, fma(U[o + 28], x4, fma(
            U[o + 21], x5, fma(U[o + 14], x6, fma(U[o + 7], x7, b[i])))))))
        x[i] = xi
        x7, x6, x5, x4, x3, x2, x1 = x6, x5, x4, x3, x2, x1, xi
    x1 = x2 = x3 = x4 = x5 = x6 = x7 = 0.0
    for m in range(nn - 1, -1, -1):
        # column 4m + q has 7 − q terms below the diagonal
        i = 4 * m + 3
        o = 8 * (i + 7)
        xi = fma(U[o + 1], x1, fma(U[o + 2], x2, fma(U[o + 3], x3, fma(U[o + 4], x4, x[i] * U[o]))))
        x[i] = xi
        x7, x6, x5, x4, x3, x2, x1 = x6, x5, x4, x3, x2, x1, xi
        i -= 1
        o -= 8
        xi = fma(U[o + 1], x1, fma(U[o + 2], x2, fma(U[o + 3], x3, fma(U[o + 4], x4, fma(U[o + 5], x5, x[i] * U[o])))))
        x[i] = xi
        x7, x6, x5, x4, x3, x2, x1 = x6, x5, x4, x3, x2, x1, xi
        i -= 1
        o -= 8
        xi = fma(U[o + 1], x1, fma(U[o + 2], x2, fma(U[o + 3], x3, fma(U[o + 4], x4, fma(
            U[o + 5], x5, fma(U[o + 6], x6, x[i] * U[o]))))))
        x[i] = xi
        x7, x6, x5, x4, x3, x2, x1 = x6, x5, x4, x3, x2, x1, xi
        i -= 1
        o -= 8
        xi = fma(U[o + 1], x1, fma(U[o + 2], x2, fma(U[o + 3], x3, fma(U[o + 4], x4, fma(
            U[o + 5], x5, fma(U[o + 6], x6, fma(U[o + 7], x7, x[i] * U[o])))))))
        x[i] = xi
        x7, x6, x5, x4, x3, x2, x1 = x6, x5, x4, x3, x2, x1, xi


def factor_arrays(cb: np.ndarray) -> np.ndarray:
    """The array U of :func:`band_solve` from a LAPACK lower band Cholesky factor ``cb`` (8, n)
    (``K̂ = C Cᵀ``, so ``L = C / diag(C)`` and ``D = diag(C)²``)."""
    n = cb.shape[1]
    U = np.zeros((n + 7, 8))
    U[7:, 0] = 1.0 / cb[0] ** 2
    for k in range(1, 8):
        U[7:7 + n - k, k] = -cb[k, : n - k] / cb[0, : n - k]
    return U.ravel()


@njit(cache=True)
def w_coefficients(h):
    """Entries of the consistent ∫NᵀN operator W on elements of length h (h/420 folded in)."""
    c = h / 420.0
    return (156.0 * c, 22.0 * h * c, 54.0 * c, 13.0 * h * c, 4.0 * h * h * c, 3.0 * h * h * c, 312.0 * c,
            8.0 * h * h * c)


@njit(cache=True)
def apply_w(y, h, out, off):
    """out[4k+off+{0,1}] = (W y)[k] for a field y (2 per node: w, θ) on a uniform mesh."""
    nn = y.shape[0] // 2
    k156, k22, k54, k13, k4, k3, k312, k8 = w_coefficients(h)
    # first node (only element 0)
    out[off] = fma(k156, y[0], fma(k22, y[1], fma(k54, y[2], -k13 * y[3])))
    out[off + 1] = fma(k22, y[0], fma(k4, y[1], fma(k13, y[2], -k3 * y[3])))
    for k in range(1, nn - 1):
        wl, tl, wc, tc, wr, tr = y[2 * k - 2], y[2 * k - 1], y[2 * k], y[2 * k + 1], y[2 * k + 2], y[2 * k + 3]
        out[4 * k + off] = fma(k54, wl + wr, fma(k312, wc, k13 * (tl - tr)))
        out[4 * k + off + 1] = fma(k8, tc, fma(-k3, tl + tr, k13 * (wr - wl)))
    k = nn - 1
    wl, tl, wc, tc = y[2 * k - 2], y[2 * k - 1], y[2 * k], y[2 * k + 1]
    out[4 * k + off] = fma(k54, wl, fma(k13, tl, fma(k156, wc, -k22 * tc)))
    out[4 * k + off + 1] = fma(-k13, wl, fma(-k3, tl, fma(-k22, wc, k4 * tc)))


@njit(cache=True)
def track_rhs(u, v, a, c, m1, m2, c1, c2, h, yr, ys, r):
    """r = M (a0 u + a2 v + a3 a) + C (a1 u + a4 v + a5 a) for the uniform double beam."""
    nn = u.shape[0] // 4
    for k in range(nn):
        for d in range(2):
            ir, js = 4 * k + d, 4 * k + 2 + d
            pr = fma(c[3], a[ir], fma(c[2], v[ir], c[0] * u[ir]))
            ps = fma(c[3], a[js], fma(c[2], v[js], c[0] * u[js]))
            qr = fma(c[5], a[ir], fma(c[4], v[ir], c[1] * u[ir]))
            qs = fma(c[5], a[js], fma(c[4], v[js], c[1] * u[js]))
            dq = qr - qs
            yr[2 * k + d] = fma(c1, dq, m1 * pr)
            ys[2 * k + d] = fma(c2, qs, fma(-c1, dq, m2 * ps))
    apply_w(yr, h, r, 0)
    apply_w(ys, h, r, 2)


@njit(cache=True)
def _shape(xi, h, N):
    N[0] = 1.0 - 3.0 * xi * xi + 2.0 * xi ** 3
    N[1] = h * (xi - 2.0 * xi * xi + xi ** 3)
    N[2] = 3.0 * xi * xi - 2.0 * xi ** 3
    N[3] = h * (xi ** 3 - xi * xi)


@njit(cache=True)
def wheel_elements(x0, vt, x_left, h, n_el, ew, Nw):
    """Element ``ew[j]`` and shape functions ``Nw[j]`` of every wheel, at x0[j] + vt on a mesh
    starting at x_left."""
    for j in range(x0.shape[0]):
        tt = (x0[j] + vt - x_left) / h
        e = int(np.floor(tt))
        e = min(max(e, 0), n_el - 1)
        ew[j] = e
        _shape(tt - e, h, Nw[j])


@njit(cache=True)
def column_slot(slot_node, j, e, nd):
    """Slot (0 or 1) holding the cached K̂⁻¹ columns of node e + nd for wheel j on element e, and
    whether they must be solved into it now (the slot of the node left behind is reused)."""
    node = e + nd
    for sl in range(2):
        if slot_node[j, sl] == node:
            return sl, False
    found = 1 if slot_node[j, 0] == e + 1 - nd else 0
    slot_node[j, found] = node
    return found, True


@njit(cache=True)
def _solve_small(A, b, n):
    """Gaussian elimination with partial pivoting, in place; solution in b."""
    for k in range(n):
        piv = k
        for i in range(k + 1, n):
            if abs(A[i, k]) > abs(A[piv, k]):
                piv = i
        if piv != k:
            for j in range(n):
                t = A[k, j]
                A[k, j] = A[piv, j]
                A[piv, j] = t
            t = b[k]
            b[k] = b[piv]
            b[piv] = t
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            for j in range(k, n):
                A[i, j] -= f * A[k, j]
            b[i] -= f * b[k]
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for j in range(k + 1, n):
            acc -= A[k, j] * b[j]
        b[k] = acc / A[k, k]


@njit(cache=True)
def _contact(delta, CH, linear, P0, d0, klin):
    """Contact force and tangent for compression delta."""
    if linear:
        return P0 + klin * (delta - d0), klin
    if delta <= 0.0:
        return 0.0, 0.0
    sq = np.sqrt(delta)
    return CH * delta * sq, 1.5 * CH * sq


@njit(cache=True)
def _rail_at(u, e, N):
    b = 4 * e
    return N[0] * u[b] + N[1] * u[b + 1] + N[2] * u[b + 4] + N[3] * u[b + 5]


@njit(cache=True)
def _node_moment(u, b, node, last, h, EI):
    """M = -EI w'' at a node (DOF b = its w): mean of the two adjacent elements' end values,
    or the one element's value at a mesh end."""
    if node == 0:
        return -EI * (-6.0 * u[b] - 4.0 * h * u[b + 1] + 6.0 * u[b + 4] - 2.0 * h * u[b + 5]) / (h * h)
    if node == last:
        return -EI * (6.0 * u[b - 4] + 2.0 * h * u[b - 3] - 6.0 * u[b] + 4.0 * h * u[b + 1]) / (h * h)
    return -EI * (6.0 * (u[b - 4] - 2.0 * u[b] + u[b + 4]) + 2.0 * h * (u[b - 3] - u[b + 5])) / (2.0 * h * h)


@njit(cache=True)
def run_kernel(
    n_steps, dt, coef, gamma,
    U, m1, m2, c1, c2, x_left, h, n_el,
    x0, speed, loads, vehicle_on,
    Mv, Cv, Hv, gv, wdof,
    CH, linear, P0, d0, klin, tol, max_iter,
    eta_w,
    u, v, a, z, zd, zdd, F,
    window,
    rec_every, obs_idx, obs_coef, obs_max, rec_obs, rec_F, rec_z, rec_zdd, rec_delta,
    zone_nodes, EIr, EIs, kpad_node, kbed_node, env_max, env_min,
    zone_lo, zone_hi, max_disp,
    summ, loss_steps, out_int,
):
    """Advance one realisation ``n_steps`` steps; state arrays are updated in place.

    ``out_int`` = [status, failing step, failing wheel, max Newton iterations].
    """
    n = u.shape[0]
    nw = x0.shape[0]
    nv = Mv.shape[0]
    r = np.zeros(n)
    un = np.zeros(n)
    yr = np.zeros(n // 2)
    ys = np.zeros(n // 2)
    G = np.zeros((nw, 2, 2, n))
    slot_node = -np.ones((nw, 2), dtype=np.int64)
    unit = np.zeros(n)
    Nw = np.zeros((nw, 4))
    ew = np.zeros(nw, dtype=np.int64)
    gsl = np.zeros((nw, 4), dtype=np.int64)
    wfree = np.zeros(nw)
    Atr = np.zeros((nw, nw))
    Ctot = np.zeros((nw, nw))
    zp = np.zeros(nv)
    zq = np.zeros(nv)
    rv = np.zeros(nv)
    zfree = np.zeros(nv)
    Jm = np.zeros((nw, nw))
    rhs = np.zeros(nw)
    dfree = np.zeros(nw)
    fk = np.zeros(nw)
    dk = np.zeros(nw)
    etaw = np.zeros(nw)
    a0, a2, a3 = coef[0], coef[2], coef[3]
    a1, a4, a5 = coef[1], coef[4], coef[5]
    nz = zone_nodes.shape[0]
    nn_last = n // 4 - 1

    for step in range(1, n_steps + 1):
        t = step * dt
        track_rhs(u, v, a, coef, m1, m2, c1, c2, h, yr, ys, r)
        wheel_elements(x0, speed * t, x_left, h, n_el, ew, Nw)
        if vehicle_on:
            # columns of K̂⁻¹ for the rail DOFs of each wheel's element
            for j in range(nw):
                for nd in range(2):
                    found, new = column_slot(slot_node, j, ew[j], nd)
                    if new:
                        for dd in range(2):
                            unit[:] = 0.0
                            unit[4 * (ew[j] + nd) + dd] = 1.0
                            band_solve(U, unit, G[j, found, dd])
                    gsl[j, 2 * nd] = 2 * found
                    gsl[j, 2 * nd + 1] = 2 * found + 1
            # vehicle free response
            for i in range(nv):
                zp[i] = a0 * z[i] + a2 * zd[i] + a3 * zdd[i]
                zq[i] = a1 * z[i] + a4 * zd[i] + a5 * zdd[i]
            for i in range(nv):
                acc = gv[i]
                for k in range(nv):
                    acc += Mv[i, k] * zp[k] + Cv[i, k] * zq[k]
                rv[i] = acc
            for i in range(nv):
                acc = 0.0
                for k in range(nv):
                    acc += Hv[i, k] * rv[k]
                zfree[i] = acc
            # free rail displacement at the wheels, compliance
            for j in range(nw):
                lo = min(max(0, 4 * ew[j] + 2 - window // 2), max(0, n - window))
                hi = min(n, lo + window)
                g0 = G[j, gsl[j, 0] // 2, gsl[j, 0] % 2]
                g1 = G[j, gsl[j, 1] // 2, gsl[j, 1] % 2]
                g2 = G[j, gsl[j, 2] // 2, gsl[j, 2] % 2]
                g3 = G[j, gsl[j, 3] // 2, gsl[j, 3] % 2]
                # two partial sums (even and odd rows) halve the chain of dependent additions
                s0 = s1 = s2 = s3 = t0 = t1 = t2 = t3 = 0.0
                for i in range(lo, hi - 1, 2):
                    ri = r[i]
                    rn = r[i + 1]
                    s0 = fma(g0[i], ri, s0)
                    s1 = fma(g1[i], ri, s1)
                    s2 = fma(g2[i], ri, s2)
                    s3 = fma(g3[i], ri, s3)
                    t0 = fma(g0[i + 1], rn, t0)
                    t1 = fma(g1[i + 1], rn, t1)
                    t2 = fma(g2[i + 1], rn, t2)
                    t3 = fma(g3[i + 1], rn, t3)
                if (hi - lo) % 2 == 1:
                    ri = r[hi - 1]
                    s0 = fma(g0[hi - 1], ri, s0)
                    s1 = fma(g1[hi - 1], ri, s1)
                    s2 = fma(g2[hi - 1], ri, s2)
                    s3 = fma(g3[hi - 1], ri, s3)
                wfree[j] = Nw[j, 0] * (s0 + t0) + Nw[j, 1] * (s1 + t1) + Nw[j, 2] * (s2 + t2) + Nw[j, 3] * (s3 + t3)
                for i2 in range(nw):
                    b2 = 4 * ew[i2]
                    acc = 0.0
                    for d in range(4):
                        gd = G[j, gsl[j, d] // 2, gsl[j, d] % 2]
                        acc += Nw[j, d] * (Nw[i2, 0] * gd[b2] + Nw[i2, 1] * gd[b2 + 1]
                                           + Nw[i2, 2] * gd[b2 + 4] + Nw[i2, 3] * gd[b2 + 5])
                    Atr[i2, j] = acc
            for i2 in range(nw):
                for j in range(nw):
                    Ctot[i2, j] = Atr[i2, j] + Hv[wdof[i2], wdof[j]]
            for j in range(nw):
                etaw[j] = eta_w[step, j]
                dfree[j] = zfree[wdof[j]] - wfree[j] - etaw[j]
            # Newton on the contact forces, from the previous step's forces
            converged = False
            for it in range(max_iter):
                for i2 in range(nw):
                    acc = dfree[i2]
                    for j in range(nw):
                        acc -= Ctot[i2, j] * F[j]
                    fk[i2], dk[i2] = _contact(acc, CH, linear, P0[i2], d0[i2], klin[i2])
                for i2 in range(nw):
                    rhs[i2] = fk[i2] - F[i2]
                    for j in range(nw):
                        Jm[i2, j] = dk[i2] * Ctot[i2, j]
                    Jm[i2, i2] += 1.0
                _solve_small(Jm, rhs, nw)
                dmax = 0.0
                for j in range(nw):
                    F[j] += rhs[j]
                    dmax = max(dmax, abs(rhs[j]))
                out_int[3] = max(out_int[3], it + 1)
                if dmax <= tol:
                    converged = True
                    break
            if not converged:
                out_int[0] = NO_CONVERGENCE
                out_int[1] = step
                return
        else:
            for j in range(nw):
                F[j] = loads[j]
        # track solve with the wheel forces
        for j in range(nw):
            b = 4 * ew[j]
            r[b] += Nw[j, 0] * F[j]
            r[b + 1] += Nw[j, 1] * F[j]
            r[b + 4] += Nw[j, 2] * F[j]
            r[b + 5] += Nw[j, 3] * F[j]
        band_solve(U, r, un)
        for i in range(n):
            anew = a0 * (un[i] - u[i]) - a2 * v[i] - a3 * a[i]
            v[i] += dt * ((1.0 - gamma) * a[i] + gamma * anew)
            a[i] = anew
            u[i] = un[i]
        if vehicle_on:
            for i in range(nv):
                znew = zfree[i]
                for j in range(nw):
                    znew -= Hv[i, wdof[j]] * F[j]
                anew = a0 * (znew - z[i]) - a2 * zd[i] - a3 * zdd[i]
                zd[i] += dt * ((1.0 - gamma) * zdd[i] + gamma * anew)
                zdd[i] = anew
                z[i] = znew
        # residual of the contact law in the final state, divergence, summaries
        record = rec_every > 0 and step % rec_every == 0
        irec = step // rec_every if record else 0
        for j in range(nw):
            xj = x0[j] + speed * t
            wr = _rail_at(u, ew[j], Nw[j])
            Fj = F[j]
            bad = not np.isfinite(Fj) or not abs(wr) <= max_disp
            if vehicle_on:
                dl = z[wdof[j]] - wr - etaw[j]
                fres, dres = _contact(dl, CH, linear, P0[j], d0[j], klin[j])
                summ[S_RES] = max(summ[S_RES], abs(fres - Fj))
                if record:
                    rec_delta[irec, j] = dl
                bad = bad or not abs(z[wdof[j]]) <= max_disp
            if bad:
                out_int[0] = DIVERGED
                out_int[1] = step
                out_int[2] = j
                return
            if Fj <= 0.0:
                loss_steps[j] += 1
            if xj >= zone_lo and xj <= zone_hi:
                summ[S_FMAX] = max(summ[S_FMAX], Fj)
                summ[S_FMIN] = min(summ[S_FMIN], Fj)
                summ[S_FSUM] += Fj
                summ[S_FSQ] += Fj * Fj
                summ[S_FCOUNT] += 1.0
                if Fj <= 0.0:
                    summ[S_LOSS] += 1.0
        if vehicle_on:
            xc = x0[0] + speed * t - 0.5 * (x0[0] - x0[nw - 1])
            if xc >= zone_lo and xc <= zone_hi:
                summ[S_ACC_MAX] = max(summ[S_ACC_MAX], abs(zdd[0]))
                summ[S_ACC_SQ] += zdd[0] * zdd[0]
                summ[S_ACC_COUNT] += 1.0
        # envelopes over the measured zone (written out: a helper function here, even inlined,
        # made the whole step twice as slow with numba 0.68)
        for kz in range(nz):
            node = zone_nodes[kz]
            b = 4 * node
            wr_ = u[b]
            ws_ = u[b + 2]
            mr = _node_moment(u, b, node, nn_last, h, EIr)
            ms = _node_moment(u, b + 2, node, nn_last, h, EIs)
            padf = kpad_node[kz] * (wr_ - ws_) + c1 * (v[b] - v[b + 2])
            bedf = kbed_node[kz] * ws_ + c2 * v[b + 2]
            if wr_ > env_max[0, kz]:
                env_max[0, kz] = wr_
            if wr_ < env_min[0, kz]:
                env_min[0, kz] = wr_
            if ws_ > env_max[1, kz]:
                env_max[1, kz] = ws_
            if ws_ < env_min[1, kz]:
                env_min[1, kz] = ws_
            if mr > env_max[2, kz]:
                env_max[2, kz] = mr
            if mr < env_min[2, kz]:
                env_min[2, kz] = mr
            if ms > env_max[3, kz]:
                env_max[3, kz] = ms
            if ms < env_min[3, kz]:
                env_min[3, kz] = ms
            if padf > env_max[4, kz]:
                env_max[4, kz] = padf
            if padf < env_min[4, kz]:
                env_min[4, kz] = padf
            if bedf > env_max[5, kz]:
                env_max[5, kz] = bedf
            if bedf < env_min[5, kz]:
                env_min[5, kz] = bedf
        for o in range(obs_idx.shape[0]):
            for qn in range(obs_idx.shape[1]):
                acc = 0.0
                for k in range(obs_idx.shape[2]):
                    acc += obs_coef[o, qn, k] * u[obs_idx[o, qn, k]]
                if acc > obs_max[qn, o]:
                    obs_max[qn, o] = acc
                if record:
                    rec_obs[irec, qn, o] = acc
        if record:
            for j in range(nw):
                rec_F[irec, j] = F[j]
            for i in range(nv):
                rec_z[irec, i] = z[i]
                rec_zdd[irec, i] = zdd[i]
