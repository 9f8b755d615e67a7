"""Model-free PD-QP: (QP) with ψ0, ψ1 of eq. (26) (fully actuated) or (36) (underactuated), Table III.

.. math::

    \\min_{u,\\delta}\\ (u - u_{ref})^T (u - u_{ref}) + 1000\\,\\delta^2 \\quad\\text{s.t.}\\quad
    (\\alpha(e) e^T + \\dot e^T)(K_p e + K_d \\dot e) + (\\alpha(e) e^T + \\dot e^T) J_e^{-T} u \\le \\delta,
    \\quad |u| \\le \\bar u

with u_ref = u_PD = −K_p e − K_d ė (27), J_e = I and, on a fully actuated robot, e = q − q_d(t)
(26); Table III writes the second factor's prefix as "(α(y)yᵀ + ẏᵀ)" in the cart-pole row, the
same e (SPEC §2). On an underactuated robot e is y_t = q^a − q^a_d(t), the actuated joints against
time-parameterised references (35), so J_y = Bᵀ and ψ1 multiplies u directly: (36). The QP needs
no model: D, C, G appear nowhere, and the class runs without one (``model=None``, then V is NaN).

Theorem 1 (fully actuated): every locally Lipschitz selection of the feasible set makes the closed
loop uniformly ultimately bounded when 0 < k0 < k_p (k_d − k1) / k_d². The paper gives no
convergence guarantee for (36) (the coupling with the unactuated joint, Sec. V-B). With the limits
inactive, u = u_PD is feasible with δ = 0, so the QP returns the PD law itself; it differs from PD
only when a limit binds, where it trades the PD direction for the CLF decrease.

**N states in one call.** :meth:`ModelFreePDQP.batch` builds the N QPs with numpy (the reference is
evaluated once per distinct t) and solves them with the solver of
:func:`pdqp_gym.qp.solve_clf_box_batch`: no Python loop over the rows. It equals N scalar calls to
rounding (tests/baselines/test_batch.py, 1e-12). The step clock is per-robot state, so a controller with
``step_clock=True`` refuses a batch.

The biped's q^a_d(t) are the actuated joints along the nominal closed-loop step
(``Biped5Gait.actuated_reference``, ``pdqp_gym.references.design_gait``). Solved exactly by
:func:`pdqp_gym.qp.solve_box_qp`.

**The step clock.** The biped's q^a_d(t) is one step long. With ``step_clock=True`` (the documented
default on the walking gait, ``pdqp_gym.baselines.defaults.BIPED5_WALK``) the controller evaluates it
at t_step, the time since the current step began, which it reads from its own inputs
(:class:`pdqp_gym.references.step_clock.StepClock`: the relabelling of the legs at a touchdown makes the
swing foot's position jump back by 2ℓ). So the standard loop ``u = ctrl(info["t"], info["q"],
info["qd"])`` walks step after step (``Biped5Walk``); with one step per episode from t = 0,
t_step = t. Without the clock (the class default) q^a_d is evaluated at t. The clock is state:
:meth:`reset` restarts it, and a call at an earlier t than the last one starts a new step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pdqp_gym.baselines.base import BatchResult
from pdqp_gym.baselines.clf import check_delta_weight, pd_clf_columns, pd_clf_row
from pdqp_gym.baselines.joint_pd import JointPD
from pdqp_gym.models import RobotModel
from pdqp_gym.qp import ClfBoxQP, solve_box_qp
from pdqp_gym.qp.clf_box_batch import INVALID, STATUS_NAMES, solve_columns, sum_rows
from pdqp_gym.references.step_clock import StepClock


class ModelFreePDQP(JointPD):
    """Model-free PD-QP (26) / (36), Table III.

    Args:
        model: nominal model, only for the diagnostic V ((15) or (24)); None to run without one
            (then give ``u_max``; V is NaN).
        reference: q_d(t) (``JointReference`` of every joint, or of the m actuated joints), or a
            gait with ``actuated_reference()``.
        Kp, Kd: diagonal gains (scalar, one value per input, or a diagonal matrix).
        k0: α(e) = k0 / (1 + |e|), eq. (16).
        u_max: input limits [N or N·m] (default: the model's).
        delta_weight: weight of δ² in the cost (1000 in Table III).
        solver: ``"exact"`` (default) or a qpsolvers name for cross-checks.
        step_clock: evaluate q^a_d on the step clock (module docstring): needs a gait (a reference
            with ``step_length``) on the biped's model.

    Attributes:
        clock: the :class:`~pdqp_gym.references.step_clock.StepClock`, or None (q_d at t).
    """

    name = "mf_pdqp"
    has_clf = True

    def __init__(
        self,
        model: RobotModel | None,
        reference: Any,
        Kp: Any,
        Kd: Any,
        k0: float = 0.0,
        u_max: Any = None,
        delta_weight: float = 1000.0,
        solver: str = "exact",
        step_clock: bool = False,
    ) -> None:
        super().__init__(model, reference, Kp, Kd, k0, u_max)
        self.delta_weight = check_delta_weight(delta_weight)
        self.solver = solver
        self.step_clock = bool(step_clock)
        self.clock: StepClock | None = None
        if self.step_clock:
            ell = getattr(reference, "step_length", None)
            if ell is None or self.indices is None or not hasattr(model, "Lc"):
                raise ValueError("step_clock=True needs a gait reference (with a step_length) on the "
                                 "biped's model")  # fmt: skip
            self.clock = StepClock(model.Lc, model.Lt, ell)
        if self.indices is None:
            self._warn_outside_guarantee(model_based=False)

    def reset(self) -> None:
        """Clear the counters, the diagnostics and the step clock (call at the start of an episode)."""
        super().reset()
        if self.clock is not None:
            self.clock.reset()

    def reference_time(self, t: float, q: list[float]) -> float:
        """The time q_d is evaluated at: t, or t_step on the step clock."""
        return t if self.clock is None else self.clock(t, q)

    def build(self, t: float, q: list[float], qd: list[float]) -> ClfBoxQP:
        """The QP of (26) / (36) at a state."""
        if self.indices is not None:  # y_t = q^a − q^a_d(t), eq. (35), on the step clock if any
            t = self.reference_time(t, q)
            q, qd = self.tracked(q, qd)
        q_d, v_d, _ = self.joint_reference.evaluate(t)
        u_pd, psi1, psi0 = pd_clf_row(q, qd, q_d, v_d, self._kp, self._kd, self._k0)  # eqs. (26), (27)
        return ClfBoxQP(u_pd, psi1, psi0, self.delta_weight, self._u_max)

    def batch(self, t: Any, q: Any, qd: Any, u_ref_offset: Any = None, *, u_ref: Any = None) -> BatchResult:
        """(26) / (36) for N states in one call (:meth:`Controller.batch
        <pdqp_gym.baselines.Controller.batch>` for the arguments, the fallback rows and the counters),
        vectorised: the QPs are built with numpy on (m, N) columns
        (:func:`pdqp_gym.baselines.clf.pd_clf_columns`) and solved by
        :func:`pdqp_gym.qp.clf_box_batch.solve_columns`.

        Raises:
            ValueError: mismatched shapes, or a controller on the step clock (one clock per robot).
        """
        if self.clock is not None:
            raise ValueError("a controller with step_clock=True keeps one robot's step clock; "
                             "batch N robots with one controller each, or without the clock")  # fmt: skip
        t, q, qd, ok = self._batch_state(t, q, qd)
        n_rows = q.shape[0]
        offset = self._batch_inputs(u_ref_offset, n_rows, "u_ref_offset")
        ref = self._batch_inputs(u_ref, n_rows, "u_ref")
        all_ok = ok is None
        if not all_ok:
            t = np.where(ok, t, 0.0)
        x, xd = q.T, qd.T
        if self.indices is not None:  # y_t = q^a − q^a_d(t), eq. (35)
            x, xd = x[self.indices], xd[self.indices]
        q_d, v_d = self._reference_columns(t)
        cols = self._columns
        with np.errstate(invalid="ignore", over="ignore"):
            u_pd, psi1, psi0 = pd_clf_columns(x, xd, q_d, v_d, cols[0], cols[1], self._k0)  # eqs. (26), (27)
            if ref is not None:
                u_pd = np.array(ref.T, dtype=np.float64)
            elif offset is not None:
                u_pd = u_pd + offset.T
            if all_ok:
                all_ok = bool(np.isfinite(sum_rows(u_pd).sum() + psi0.sum()))
                ok = None if all_ok else np.ones(n_rows, dtype=bool)
            if not all_ok:
                ok &= np.isfinite(sum_rows(u_pd)) & np.isfinite(psi0)
                u_pd, psi1, psi0 = np.where(ok, u_pd, 0.0), np.where(ok, psi1, 0.0), np.where(ok, psi0, 0.0)
            u, delta, code = solve_columns(u_pd, psi1, psi0, self.delta_weight, cols[2])
            clf_g = psi0 + sum_rows(psi1 * u)
        if not all_ok:
            code[~ok] = INVALID
        bad = code == INVALID
        n_bad = int(np.count_nonzero(bad))
        if n_bad:
            unusable = np.zeros(n_rows, dtype=bool) if ok is None else ~ok
            u[:, unusable] = 0.0  # the state or the reference is not usable: zero input, as the scalar call
            delta[bad] = clf_g[bad] = np.nan
            u_pd[:, unusable] = np.nan
            psi1 = np.where(bad, np.nan, psi1)
        self.calls += n_rows
        self.fallbacks += n_bad
        return BatchResult(u.T, u_pd.T, delta, clf_g, psi1.T, _STATUS_TABLE[code])

    def batch_columns(self, x: np.ndarray, xd: np.ndarray, q_d: np.ndarray, v_d: np.ndarray,
                      offset: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """:meth:`batch`'s arithmetic without its checks, on columns: ``(u (m, N), δ (N,), status (N,))``
        of :func:`~pdqp_gym.qp.clf_box_batch.solve_columns` for N tracked states x, ẋ (m, N) against
        q_d, q̇_d (m, 1) or (m, N), with u_ref = u_PD + ``offset`` (m, N) (or u_PD). For a caller that keeps
        its states valid and finite (a vector env's running robots): a row with the status ``INVALID``
        is not given :meth:`batch`'s zero fallback, so such a caller calls :meth:`batch` for it. Counts the
        rows in :attr:`calls`."""
        cols = self._columns
        with np.errstate(invalid="ignore", over="ignore"):
            u_pd, psi1, psi0 = pd_clf_columns(x, xd, q_d, v_d, cols[0], cols[1], self._k0)  # eqs. (26), (27)
            if offset is not None:
                u_pd += offset
        self.calls += x.shape[1]
        return solve_columns(u_pd, psi1, psi0, self.delta_weight, cols[2])

    def solve_rows(self, q: list[list[float]], qd: list[list[float]], q_d: list[list[float]],
                   v_d: list[list[float]], offset: list[list[float]]) -> tuple[list, list, list]:  # fmt: skip
        """:meth:`__call__`'s arithmetic for N valid states, one row at a time without its checks and
        diagnostics: ``(u, δ, clf_active)``, a list each, row k bit for bit what ``ctrl(t_k, q[k], qd[k],
        u_ref_offset=offset[k])`` gives at q_d(t_k) = q_d[k], q̇_d(t_k) = v_d[k] (lists of floats). For a
        caller that keeps its states valid (a vector env's running robots, below the size where
        :meth:`batch_columns` pays); fully actuated only. Counts the rows in :attr:`calls`."""
        kp, kd, k0, w, lim = self._kp, self._kd, self._k0, self.delta_weight, self._u_max
        out_u, out_delta, out_active = [], [], []
        for x, xd, x_d, xd_d, off in zip(q, qd, q_d, v_d, offset):
            u_pd, psi1, psi0 = pd_clf_row(x, xd, x_d, xd_d, kp, kd, k0)  # eqs. (26), (27)
            if any(off):  # u_ref = u_PD + r, as _retarget
                u_pd = [r + o for r, o in zip(u_pd, off)]
            u, _, delta, _, status = solve_box_qp(ClfBoxQP(u_pd, psi1, psi0, w, lim))
            out_u.append(u)
            out_delta.append(delta)
            out_active.append(status == "clf_active")
        self.calls += len(out_u)
        return out_u, out_delta, out_active

    def compiled_rows(self, state: np.ndarray, q_d: np.ndarray, v_d: np.ndarray,
                      offset: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """:meth:`solve_rows` compiled (:func:`pdqp_gym.qp.clf_box_jit.pd_qp_rows`, needs Numba): ``(u (N, m),
        δ (N,), clf_active (N,))`` for N valid fully actuated states (q, q̇) as the rows of ``state`` (N, 2m)
        against q_d, q̇_d (N, m), u_ref = u_PD + ``offset`` (N, m), all C-contiguous; each row bit for bit
        the scalar call. Counts the rows in :attr:`calls`."""
        from pdqp_gym.qp.clf_box_jit import pd_qp_rows

        cols = self._columns
        flat = getattr(self, "_flat_columns", None)
        if (
            flat is None or flat[0] is not cols
        ):  # (K_p, K_d, ū) as C-contiguous (m,) arrays, cached with _columns
            flat = self._flat_columns = (cols, *(np.ascontiguousarray(c[:, 0]) for c in cols))
        _, kp, kd, lim = flat
        self.calls += state.shape[0]
        return pd_qp_rows(state, q_d, v_d, kp, kd, self._k0, offset, self.delta_weight, lim)

    @property
    def _columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(K_p, K_d, ū)`` diagonals as (m, 1) columns, cached while the gains and limits stay the same."""
        key = (self._kp, self._kd, self._u_max)
        cache = getattr(self, "_columns_cache", None)
        if cache is None or cache[0] != key:
            cache = (key, tuple(np.array(v, dtype=np.float64)[:, None] for v in key))
            self._columns_cache = cache
        return cache[1]

    def _reference_columns(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q_d, q̇_d)`` at the rows' times: (m, 1) when all rows share one t, else (m, N), one evaluation
        per distinct t."""
        evaluate = self.joint_reference.evaluate
        n_rows = t.shape[0]
        if n_rows == 0 or not (t != t[0]).any():
            q_d, v_d, _ = evaluate(float(t[0]) if n_rows else 0.0)
            return np.array(q_d)[:, None], np.array(v_d)[:, None]
        times, inverse = np.unique(t, return_inverse=True)
        values = [evaluate(float(v)) for v in times]
        return np.array([v[0] for v in values]).T[:, inverse], np.array([v[1] for v in values]).T[:, inverse]


_STATUS_TABLE = np.array([STATUS_NAMES[k] for k in range(len(STATUS_NAMES))])
"""Status names by :func:`pdqp_gym.qp.solve_clf_box_batch`'s codes (its INVALID is the fallback)."""
