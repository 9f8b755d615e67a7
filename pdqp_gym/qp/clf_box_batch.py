"""The exact CLF-box solver for N problems in one call, vectorised over the batch with numpy.

Each row k is the QP of Table III that :func:`pdqp_gym.qp.solve_clf_box` solves:

.. math::

    \\min_{u,\\delta}\\ |u - u_{ref}|^2 + w\\,\\delta^2
    \\quad\\text{s.t.}\\quad \\psi_1 u + \\psi_0 \\le \\delta,\\qquad -\\bar u \\le u \\le \\bar u

and the method is the same closed form (SPEC §3): u(λ) = clip(u_ref − λ ψ1ᵀ / 2), δ(λ) = λ / (2w),
and the CLF row's residual φ(λ) is piecewise linear and decreasing in the multiplier λ ≥ 0. Per row,
φ is evaluated at all of its (at most 2m) breakpoints at once; the first breakpoint where φ ≤ 0 closes
the root's segment, and φ = 0 is solved on that segment in closed form. There is no loop over problems
in Python: every step is one numpy operation on an (m, N) or (2m, m, N) array (:func:`solve_columns`:
the batch on the last axis, where numpy's loops are fast).

With Numba installed (the ``fast`` extra), :func:`solve_clf_box_batch` runs the scalar solver's own
arithmetic compiled, one row after the other in machine code (:func:`pdqp_gym.qp.clf_box_jit.solve_batch`:
each valid row bit for bit :func:`pdqp_gym.qp.solve_clf_box`, the fallback rows as here). Without it, and
in :func:`solve_columns` (the controllers' batches), the numpy solver below runs.

numpy's fixed cost per operation (a few µs) makes one call for few problems slower than the scalar
solver in a loop. ``python benchmarks/qp_batch.py`` measures where it pays (m = 4, load average 8–11):
at N = 64, 11.6 µs per problem against 3.1 for the scalar loop; at N = 1,024, 1.22 µs against 3.26.

Rows with non-finite data get the fallback the controllers use, u = clip(u_ref) (0 where u_ref is not
finite), δ = NaN and status :data:`INVALID`; the other rows are unaffected.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pdqp_gym.qp import clf_box_jit

INACTIVE = 0
"""Status of a row where λ = 0: clip(u_ref) satisfies the CLF row with δ = 0."""
ACTIVE = 1
"""Status of a row where λ > 0: the CLF row is active."""
INVALID = 2
"""Status of a row with non-finite data: the fallback clip(u_ref) was returned, δ = NaN."""
STATUS_NAMES = {INACTIVE: "clf_inactive", ACTIVE: "clf_active", INVALID: "fallback"}
"""The names that :class:`pdqp_gym.baselines.Diagnostics` reports for each status code."""

_ROUNDING = 8.0 * 2.220446049250313e-16
"""The scalar solver's threshold: a CLF residual this small relative to the row's terms is rounding."""
CHUNK = 2048
"""Active rows are solved in blocks of this many, so that the (rows, 2m, m) work arrays stay in cache."""


def _as_batch(u_ref: Any, psi1: Any, psi0: Any, delta_weight: Any, u_max: Any):
    """The inputs as float arrays (N, m), (N, m), (N,), w () or (N,), ū (m,) or (N, m); else ValueError."""
    u_ref = np.asarray(u_ref, dtype=np.float64)
    psi1 = np.asarray(psi1, dtype=np.float64)
    psi0 = np.asarray(psi0, dtype=np.float64)
    if u_ref.ndim != 2 or psi1.shape != u_ref.shape or psi0.shape != u_ref.shape[:1]:
        raise ValueError(
            f"solve_clf_box_batch needs u_ref (N, m), psi1 (N, m) and psi0 (N,); got u_ref {u_ref.shape}, "
            f"psi1 {psi1.shape}, psi0 {psi0.shape}"
        )
    n_rows, m = u_ref.shape
    w = np.asarray(delta_weight, dtype=np.float64)
    if w.shape not in ((), (n_rows,)):
        raise ValueError(f"delta_weight must be a scalar or shape ({n_rows},), got {w.shape}")
    lim = np.asarray(u_max, dtype=np.float64)
    if lim.shape not in ((m,), (n_rows, m)):
        raise ValueError(f"u_max must have shape ({m},) or ({n_rows}, {m}), got {lim.shape}")
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise ValueError(f"delta_weight must be finite and > 0, got {delta_weight!r}")
    if not (np.all(np.isfinite(lim)) and np.all(lim > 0)):
        raise ValueError(f"u_max must be finite and > 0, got {u_max!r}")
    return u_ref, psi1, psi0, w, lim


def solve_clf_box_batch(
    u_ref: Any, psi1: Any, psi0: Any, delta_weight: Any, u_max: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve N CLF-box QPs (module docstring) exactly, in one call.

    Args:
        u_ref: reference inputs (N, m) [N or N·m].
        psi1: CLF rows ψ1 (N, m).
        psi0: CLF constants ψ0 (N,).
        delta_weight: slack weight w > 0, a scalar or (N,) (1000 in Table III).
        u_max: box half-widths > 0, (m,) or (N, m) [N or N·m].

    Returns:
        ``(u, delta, status)``: minimisers (N, m), slacks (N,) and status codes (N,) int8
        (:data:`INACTIVE`, :data:`ACTIVE`, :data:`INVALID`).

    Raises:
        ValueError: mismatched shapes, or a weight or limit that is not finite and > 0 (these
            describe the whole batch; non-finite *problem data* only flags its own row).
    """
    u_ref, psi1, psi0, w, lim = _as_batch(u_ref, psi1, psi0, delta_weight, u_max)
    if clf_box_jit.AVAILABLE:  # the scalar solver's arithmetic, compiled, one row after the other
        n_rows, m = u_ref.shape
        c = np.ascontiguousarray
        return clf_box_jit.solve_batch(c(u_ref), c(psi1), c(psi0), c(np.broadcast_to(w, (n_rows,))),
                                       c(np.broadcast_to(lim, (n_rows, m))))  # fmt: skip
    return solve_checked(u_ref, psi1, psi0, w, lim)


def solve_checked(
    u_ref: np.ndarray, a: np.ndarray, b: np.ndarray, w: Any, lim: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`solve_clf_box_batch` on arrays it has already checked (float64; w a float or (N,), ū (m,)
    or (N, m), finite and > 0), without the checks' dozen numpy calls."""
    lim = lim[:, None] if lim.ndim == 1 else lim.T
    u, delta, status = solve_columns(u_ref.T, a.T, b, w, lim)
    return u.T.copy(), delta, status


def sum_rows(x: np.ndarray) -> np.ndarray:
    """The sum over the first axis, one vector addition per entry, in the order of the entries.

    For m ≤ 6 entries this is several times faster than ``x.sum(axis=0)`` (numpy's reductions carry a
    fixed cost of a few µs).
    """
    out = x[0].copy()
    for i in range(1, x.shape[0]):
        out += x[i]
    return out


def solve_columns(
    r: np.ndarray, a: np.ndarray, b: np.ndarray, w: Any, lim: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The solver's body on the transposed layout: ``(u (m, N), δ (N,), status (N,))`` from u_ref and
    ψ1 as (m, N), ψ0 (N,), w () or (N,), ū (m, 1) or (m, N), checked as in :func:`solve_checked`.

    numpy's loops are fast along the long batch axis; this layout keeps every operation on it.
    """
    n_rows = r.shape[1]
    status = np.zeros(n_rows, dtype=np.int8)
    delta = np.zeros(n_rows)
    with np.errstate(invalid="ignore", over="ignore"):
        u = np.minimum(np.maximum(r, -lim), lim)  # λ = 0: the clipped reference
        au = a * u
        g = b + sum_rows(au)
        valid = np.isfinite(g) & np.isfinite(sum_rows(r))  # NaN/inf anywhere in a row reaches g or u_ref
        active = valid & (g > _ROUNDING * (np.abs(b) + sum_rows(np.abs(au))))
    n_valid = np.count_nonzero(valid)
    if n_valid < n_rows:
        bad = ~valid
        status[bad] = INVALID
        delta[bad] = np.nan
        u[:, bad] = np.where(np.isfinite(u[:, bad]), u[:, bad], 0.0)
    if np.count_nonzero(active):
        rows_all = np.flatnonzero(active)
        status[rows_all] = ACTIVE
        w = np.asarray(w, dtype=np.float64)
        for start in range(0, rows_all.size, CHUNK):
            rows = rows_all[start : start + CHUNK]
            w_rows = w if w.ndim == 0 else w[rows]
            lim_rows = lim if lim.shape[1] == 1 else lim[:, rows]
            u[:, rows], delta[rows] = _active_rows(r[:, rows], a[:, rows], b[rows], w_rows, lim_rows)
    return u, delta, status


def _active_rows(r: np.ndarray, a: np.ndarray, b: np.ndarray, w: np.ndarray, lim: np.ndarray):
    """``(u (m, k), δ (k,))`` of k rows whose CLF row is violated at λ = 0 (λ > 0), by the scalar solver's
    method; r, a are (m, k), ``w`` () or (k,), ``lim`` (m, 1) or (m, k)."""
    m, k = r.shape
    inv2w = 0.5 / w
    lim3 = lim[None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        # Breakpoints where coordinate i enters or leaves its box; those ≤ 0 (or from a_i = 0) never occur.
        events = np.concatenate([2.0 * (r - lim) / a, 2.0 * (r + lim) / a], axis=0)
    events[~(events > 0.0)] = np.inf
    events.sort(axis=0)
    finite = np.isfinite(events)
    at = np.where(finite, events, 0.0)  # evaluate φ at a finite stand-in; masked below
    v = np.minimum(np.maximum(r[None, :, :] - 0.5 * at[:, None, :] * a[None, :, :], -lim3), lim3)
    phi = b - at * inv2w + sum_rows((a[None, :, :] * v).transpose(1, 0, 2))
    # The first breakpoint with φ ≤ 0 closes the root's segment; a sentinel row at +inf closes
    # the last, unbounded one.
    closes = np.concatenate([(phi <= 0.0) | ~finite, np.ones((1, k), dtype=bool)], axis=0)
    first = closes.argmax(axis=0)
    ends = np.concatenate([np.zeros((1, k)), events, np.full((1, k), np.inf)], axis=0)
    idx = np.arange(k)
    lo, hi = ends[first, idx], ends[first + 1, idx]
    mid = np.where(np.isfinite(hi), 0.5 * (lo + hi), lo + 1.0)
    # On (lo, hi) each coordinate is free or clipped to one side: φ is linear, φ(λ) = num − den·λ.
    v = r - 0.5 * mid * a
    upper, lower = v >= lim, v <= -lim
    free = ~(upper | lower)
    num = b + sum_rows(np.where(upper, a * lim, np.where(lower, -a * lim, a * r)))
    den = inv2w + sum_rows(np.where(free, 0.5 * a * a, 0.0))
    lam = np.minimum(np.maximum(num / den, lo), hi)  # rounding at a breakpoint
    u = np.minimum(np.maximum(r - 0.5 * lam * a, -lim), lim)
    g = b + sum_rows(a * u)
    delta = lam * inv2w  # KKT: δ = λ / (2w), raised to ψ1 u + ψ0 where rounding left it below
    return u, np.maximum(g, delta)
