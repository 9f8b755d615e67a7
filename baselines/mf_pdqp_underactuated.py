"""Model-free PD-QP for underactuated robots: eqs. (35)–(36) and Table III (the paper's biped).

Outputs of (35) on the actuated joints, time-parameterised: y_t = q^a − q^a_d(t), ẏ_t = q̇^a − q̇^a_d(t)
(so J_y = Bᵀ and Table III's ψ1 multiplies u directly):

.. math::

    \\min_{u,\\delta}\\ (u - u_{ref})^T (u - u_{ref}) + 1000\\,\\delta^2 \\quad\\text{s.t.}\\quad
    (\\alpha(y_t) y_t^T + \\dot y_t^T)(K_p y_t + K_d \\dot y_t) + (\\alpha(y_t) y_t^T + \\dot y_t^T) u
    \\le \\delta,
    \\quad |u| \\le 5\\ \\text{N·m}

with u_ref = u_PD = −K_p y_t − K_d ẏ_t (27) and α of (16). No model: D, C, G appear nowhere, and
with the limits inactive the QP returns u_PD itself (feasible with δ = 0). The paper gives no
convergence guarantee here (the coupling with the unactuated q1, Sec. V-B).

The biped's q^a_d(t) are the actuated joints along the nominal closed-loop step
(``Biped5Gait.actuated_reference``, ``pdqp_gym.references.design_gait``). Solved exactly by
:func:`pdqp_gym.qp.solve_clf_box`. ``model`` only serves the diagnostic V: (24) for these
outputs, D_y = (Bᵀ D⁻¹ B)⁻¹ of the nominal model.

**The step clock.** q^a_d(t) is one step long. When the reference is a gait, the controller evaluates it
at t_step, the time since the current step began, which it reads from its own inputs
(:class:`pdqp_gym.references.step_clock.StepClock`: the relabelling of the legs at a touchdown makes the
swing foot's position jump back by 2ℓ), with ``step_clock=True``: the default of
``pdqp_gym.baselines.make`` on the walking gait's envs. So the standard loop ``u = ctrl(info["t"],
info["q"], info["qd"])`` walks step after step (``Biped5Walk``); with one step per episode from t = 0,
t_step = t. Without the clock (the class default, and with a plain ``JointReference``) q^a_d is
evaluated at t.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin
from pdqp_gym.baselines.base import Controller, check_delta_weight, check_k0, diagonal_gain

from pdqp_gym.models import RobotModel
from pdqp_gym.qp import ClfBoxQP
from pdqp_gym.references import JointReference
from pdqp_gym.references.step_clock import StepClock


def actuated_reference_of(reference: Any, model: RobotModel) -> JointReference:
    """q^a_d(t): a ``JointReference`` on the m actuated joints, or ``reference.actuated_reference()``
    (a gait)."""
    if isinstance(reference, JointReference):
        ref = reference
    elif callable(getattr(reference, "actuated_reference", None)):
        ref = reference.actuated_reference()
    else:
        raise TypeError(f"cannot build actuated-joint references from {type(reference).__name__}")
    if ref.n != model.m:
        raise ValueError(f"q^a_d(t) must have one coordinate per actuated joint ({model.m}), got {ref.n}")
    return ref


class UnderactuatedModelFreePDQP(Controller):
    """Model-free PD-QP (36) / Table III on the actuated joints of an underactuated robot.

    Args:
        model: nominal model (only for ``diagnostics.V``).
        reference: q^a_d(t) as a ``JointReference`` of the m actuated joints, or a gait with
            ``actuated_reference()``.
        Kp, Kd: diagonal gains [N·m/rad, N·m·s/rad] (scalar, m values or m × m diagonal).
        k0: α(y) = k0 / (1 + |y|), eq. (16).
        u_max: torque limits [N·m] (default: the model's).
        delta_weight: weight of δ² (1000 in Table III).
        solver: ``"exact"`` (default) or a qpsolvers name for cross-checks.
        step_clock: evaluate q^a_d on the step clock (see the module docstring; needs a gait).

    Attributes:
        clock: the :class:`~pdqp_gym.references.step_clock.StepClock`, or None (q^a_d(t) at t).
    """

    name = "mf_pdqp"
    uses_model = False

    def __init__(
        self,
        model: RobotModel,
        reference: Any,
        Kp: Any,
        Kd: Any,
        k0: float = 0.0,
        u_max: Any = None,
        delta_weight: float = 1000.0,
        solver: str = "exact",
        step_clock: bool = False,
    ) -> None:
        super().__init__(model, reference, u_max)
        self.joint_reference = actuated_reference_of(reference, model)
        self.clock = None
        if step_clock:
            ell = getattr(reference, "step_length", None)
            if ell is None:
                raise ValueError("step_clock=True needs a gait reference (with a step_length)")
            self.clock = StepClock(model.Lc, model.Lt, ell)
        self._kp = diagonal_gain(Kp, self.m, "Kp")
        self._kd = diagonal_gain(Kd, self.m, "Kd")
        self.k0 = check_k0(k0)
        self.delta_weight = check_delta_weight(delta_weight)
        self.solver = solver
        self._act = list(model.actuated)

    def reset(self) -> None:
        """Clear the counters, the diagnostics and the step clock (call at the start of an episode)."""
        super().reset()
        if self.clock is not None:
            self.clock.reset()

    def parameters(self) -> dict[str, Any]:
        return {**super().parameters(), "step_clock": self.clock is not None}

    @property
    def Kp(self) -> np.ndarray:
        return np.diag(self._kp)

    @property
    def Kd(self) -> np.ndarray:
        return np.diag(self._kd)

    def qp_data(
        self, t: float, q: Any, qd: Any
    ) -> tuple[list[float], list[float], float, list[float], list[float]]:
        """``(u_ref, ψ1, ψ0, y_t, ẏ_t)`` of (35)–(36) at a state (q^a_d on the step clock, if any)."""
        q_d, v_d, _ = self.joint_reference.evaluate(t if self.clock is None else self.clock(t, q))
        y = [float(q[i]) - r for i, r in zip(self._act, q_d)]  # y_t = q^a − q^a_d(t), eq. (35)
        dy = [float(qd[i]) - r for i, r in zip(self._act, v_d)]
        pd = [kp * a + kd * b for kp, kd, a, b in zip(self._kp, self._kd, y, dy)]  # K_p y + K_d ẏ
        al = self.k0 / (1.0 + math.sqrt(sum(v * v for v in y)))  # α(y_t), eq. (16)
        psi1 = [al * a + b for a, b in zip(y, dy)]  # ψ1 = α y_tᵀ + ẏ_tᵀ, eq. (36)
        psi0 = sum(s * p for s, p in zip(psi1, pd))  # ψ0 = (α y_tᵀ + ẏ_tᵀ)(K_p y_t + K_d ẏ_t), eq. (36)
        return [-p for p in pd], psi1, psi0, y, dy  # u_ref = u_PD, eq. (27)

    def qp(self, t: float, q: Any, qd: Any) -> ClfBoxQP:
        """The QP this controller solves at a state, as data."""
        u_ref, psi1, psi0, _, _ = self.qp_data(t, q, qd)
        return ClfBoxQP(u_ref, psi1, psi0, self.delta_weight, self._u_max)

    def V(self, y: list[float], dy: list[float], q: list[float]) -> float:
        """V of (24) for y_t: ½ yᵀK_p y + ½ ẏᵀD_y ẏ + α yᵀD_y ẏ, D_y = (Bᵀ D⁻¹ B)⁻¹ (nominal model)."""
        pm, pdata = self.model.pin_model, self.model.pin_data
        pin.computeMinverse(pm, pdata, np.asarray(q, dtype=float))
        Dinv = np.triu(pdata.Minv) + np.triu(pdata.Minv, 1).T
        D_y = np.linalg.inv(Dinv[np.ix_(self._act, self._act)])
        y_, dy_ = np.asarray(y), np.asarray(dy)
        a = self.k0 / (1.0 + math.sqrt(float(y_ @ y_)))
        Ddy = D_y @ dy_
        return float(0.5 * y_ @ (np.asarray(self._kp) * y_) + 0.5 * dy_ @ Ddy + a * y_ @ Ddy)

    _offset: list[float] | None = None  # the residual hook's u_ref offset, during one call

    def __call__(self, t: float, q: Any, qd: Any, u_ref_offset: Any = None) -> np.ndarray:
        """Input u (m,) at (t, q, q̇); residual hook: ``u_ref_offset`` r makes u_ref = u_PD + r in the
        cost (38)."""
        if u_ref_offset is None:
            return super().__call__(t, q, qd)
        off = u_ref_offset.tolist() if type(u_ref_offset) is np.ndarray else [float(v) for v in u_ref_offset]
        if len(off) != self.m or not math.isfinite(sum(off)):
            raise ValueError(f"u_ref_offset must be {self.m} finite values [N·m], got {u_ref_offset!r}")
        if not any(off):
            return super().__call__(t, q, qd)
        self._offset = off
        try:
            return super().__call__(t, q, qd)
        finally:
            self._offset = None

    def _control(self, t, q, qd):
        u_ref, psi1, psi0, y, dy = self.qp_data(t, q, qd)
        if self._offset is not None:  # residual hook: u_ref = u_PD + r
            u_ref = [r + o for r, o in zip(u_ref, self._offset)]
        return self.solve_clf_box_qp(u_ref, psi1, psi0, (y, dy, q))
