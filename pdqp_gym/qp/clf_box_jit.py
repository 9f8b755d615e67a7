"""The model-free PD-QP law for N robots compiled with Numba: :func:`pd_qp_rows`.

For a few dozen robots one batched numpy call costs more than the robots' scalar calls (numpy's fixed
cost per operation, some 80 operations when a CLF row binds), and the scalar Python solver costs
2–7 µs per robot. This module runs the scalar arithmetic itself, compiled, in one call for N rows:
for each row the CLF row of (26) (``pdqp_gym.baselines.clf.pd_clf_row``, β = 0) and the exact CLF-box
solve (:func:`pdqp_gym.qp.solve_clf_box`), the same operations in the same order, so each row equals
the scalar call bit for bit (tests/qp/test_clf_box_jit.py). ``python benchmarks/vector_envs.py --law``
measures it against the scalar loop and the numpy batch.

Numba is optional (the ``fast`` extra): :data:`AVAILABLE` says whether it is installed, and without it
the callers keep the scalar Python path. The first call compiles the kernel (about a second); the
result is cached on disk beside this module.
"""

from __future__ import annotations

import math

import numpy as np

from pdqp_gym.qp.clf_box import ROUNDING

try:
    import numba
except ImportError:  # the callers fall back to the scalar Python law
    numba = None

AVAILABLE = numba is not None
"""Whether Numba is installed, so that :func:`pd_qp_rows` runs compiled."""


def _solve_row(r, s, psi0, w, u_max, u, k, events):  # pragma: no cover
    """:func:`pdqp_gym.qp.solve_clf_box` of one row (reference r, row s, constant ψ0, weight w, box u_max),
    its u written to ``u[k]``: returns ``(δ, active)``. ``events`` is scratch space (2m,)."""
    m = r.shape[0]
    inv2w = 0.5 / w
    # λ = 0, the clipped reference.
    g = psi0
    scale = abs(psi0)
    for i in range(m):
        lim = u_max[i]
        v = lim if r[i] > lim else (-lim if r[i] < -lim else r[i])
        u[k, i] = v
        g += s[i] * v
        scale += abs(s[i] * v)
    if g <= ROUNDING * scale:
        return 0.0, False
    # λ > 0: the breakpoints of φ, sorted; the first where φ ≤ 0 closes the root's segment.
    n_events = 0
    for i in range(m):
        ai = s[i]
        if ai != 0.0:
            lam_i = 2.0 * (r[i] - u_max[i]) / ai
            if lam_i > 0.0:
                events[n_events] = lam_i
                n_events += 1
            lam_i = 2.0 * (r[i] + u_max[i]) / ai
            if lam_i > 0.0:
                events[n_events] = lam_i
                n_events += 1
    sorted_events = np.sort(events[:n_events])
    lo, hi = 0.0, math.inf
    for lam_e in sorted_events:
        phi = psi0 - lam_e * inv2w
        for i in range(m):
            lim = u_max[i]
            v = r[i] - 0.5 * lam_e * s[i]
            phi += s[i] * (lim if v > lim else (-lim if v < -lim else v))
        if phi <= 0.0:
            hi = lam_e
            break
        lo = lam_e
    mid = 0.5 * (lo + hi) if hi < math.inf else lo + 1.0
    num, den = psi0, inv2w
    for i in range(m):
        lim = u_max[i]
        ai = s[i]
        v = r[i] - 0.5 * mid * ai
        if v >= lim:
            num += ai * lim
        elif v <= -lim:
            num -= ai * lim
        else:
            num += ai * r[i]
            den += 0.5 * ai * ai
    lam = num / den
    lam = lo if lam < lo else (hi if lam > hi else lam)
    half_lam = 0.5 * lam
    g = psi0
    for i in range(m):
        lim = u_max[i]
        v = r[i] - half_lam * s[i]
        v = lim if v > lim else (-lim if v < -lim else v)
        u[k, i] = v
        g += s[i] * v
    d = lam * inv2w
    return (g if g > d else d), True


def _pd_qp_rows(state, x_d, xd_d, kp, kd, k0, offset, w, u_max, u, delta, active):  # pragma: no cover
    n_rows, m = x_d.shape
    e = np.empty(m)
    ed = np.empty(m)
    pd = np.empty(m)
    s = np.empty(m)
    r = np.empty(m)
    events = np.empty(2 * m)
    for k in range(n_rows):
        # pd_clf_row: e = x − x_d, ė = ẋ − ẋ_d, K_p e + K_d ė, α(e) (16), ψ1 = α eᵀ + ėᵀ, ψ0.
        ee = 0.0
        for i in range(m):
            e[i] = state[k, i] - x_d[k, i]
            ed[i] = state[k, m + i] - xd_d[k, i]
            pd[i] = kp[i] * e[i] + kd[i] * ed[i]
            ee += e[i] * e[i]
        a_ = k0 / (1.0 + math.sqrt(ee))
        psi0 = 0.0
        moved = False
        for i in range(m):
            s[i] = a_ * e[i] + ed[i]
            psi0 += s[i] * pd[i]
            moved = moved or offset[k, i] != 0.0
        for i in range(m):  # u_ref = u_PD + r (27)
            r[i] = -pd[i] + offset[k, i] if moved else -pd[i]
        delta[k], active[k] = _solve_row(r, s, psi0, w, u_max, u, k, events)


def _batch(u_ref, a, b, w, u_max, u, delta, status):  # pragma: no cover
    """solve_clf_box_batch's rows: status 0 inactive, 1 active, 2 invalid (the fallback, as the numpy
    solver gives it: clip(u_ref), 0 where not finite, δ = NaN)."""
    n_rows, m = u_ref.shape
    events = np.empty(2 * m)
    for k in range(n_rows):
        g = b[k]
        total = 0.0
        for i in range(m):
            lim = u_max[k, i]
            rk = u_ref[k, i]
            g += a[k, i] * (lim if rk > lim else (-lim if rk < -lim else rk))
            total += rk
        if not (math.isfinite(g) and math.isfinite(total)):
            for i in range(m):
                lim = u_max[k, i]
                rk = u_ref[k, i]
                v = lim if rk > lim else (-lim if rk < -lim else rk)
                u[k, i] = v if math.isfinite(v) else 0.0
            delta[k] = math.nan
            status[k] = 2
            continue
        delta[k], act = _solve_row(u_ref[k], a[k], b[k], w[k], u_max[k], u, k, events)
        status[k] = 1 if act else 0


if AVAILABLE:  # _solve_row compiled first: the kernels call it by its global name
    _solve_row = numba.njit(cache=True, nogil=True)(_solve_row)
    _kernel = numba.njit(cache=True, nogil=True)(_pd_qp_rows)
    _batch_kernel = numba.njit(cache=True, nogil=True)(_batch)


def solve_batch(u_ref: np.ndarray, a: np.ndarray, b: np.ndarray, w: np.ndarray,
                u_max: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`pdqp_gym.qp.solve_clf_box_batch` compiled, on checked C-contiguous float64 arrays u_ref, a
    (N, m), b, w (N,), u_max (N, m): ``(u, δ, status)``, each valid row bit for bit the scalar solver's."""
    n_rows, m = u_ref.shape
    u = np.empty((n_rows, m))
    delta = np.empty(n_rows)
    status = np.empty(n_rows, dtype=np.int8)
    _batch_kernel(u_ref, a, b, w, u_max, u, delta, status)
    return u, delta, status


def pd_qp_rows(state: np.ndarray, x_d: np.ndarray, xd_d: np.ndarray, kp: np.ndarray, kd: np.ndarray,
               k0: float, offset: np.ndarray, w: float,
               u_max: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """``(u (N, m), δ (N,), clf_active (N,))`` of the model-free PD-QP (26) with u_ref = u_PD + offset for
    N valid states, each row what the scalar controller call gives. Every array is C-contiguous float64
    (one compiled signature).

    Args:
        state: the tracked coordinates and their rates (N, 2m): (x, ẋ) per row [m or rad, per s].
        x_d, xd_d: their references at each row's time (N, m).
        kp, kd: the gains' diagonals (m,); k0: k0 of α (16).
        offset: the residuals added to u_PD (N, m) [N or N·m].
        w: the slack weight (1000 in Table III); u_max: the box (m,) [N or N·m].
    """
    n_rows, m = x_d.shape
    u = np.empty((n_rows, m))
    delta = np.empty(n_rows)
    active = np.empty(n_rows, dtype=np.bool_)
    _kernel(state, x_d, xd_d, kp, kd, float(k0), offset, float(w), u_max, u, delta, active)
    return u, delta, active
