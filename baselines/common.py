"""What the PD-based controllers share: diagonal gains K_p, K_d, α(e) of (16), the errors (9)–(10), V of (15).

Fully actuated robots with e(t, q) = q − q_d(t): J_e = I and J_d = 0 (SPEC §1), so (11) reads
D (ë + q̈_d) + C (ė + q̇_d) + G = u.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from pdqp_gym.baselines.base import Controller, check_delta_weight, check_k0, diagonal_gain
from pdqp_gym.baselines.gains import check_gains, gravity_bound, inertia_bound

from pdqp_gym.models import RobotModel
from pdqp_gym.qp import ClfBoxQP
from pdqp_gym.references import JointReference


def alpha(e: list[float], k0: float) -> float:
    """α(e) = k0 / (1 + |e|) of eq. (16)."""
    return k0 / (1.0 + math.sqrt(sum(v * v for v in e)))


class PDController(Controller):
    """Base of the PD family: diagonal ``Kp``, ``Kd`` [N/m or N·m/rad, N·s/m or N·m·s/rad], ``k0``."""

    def __init__(
        self,
        model: RobotModel,
        reference: JointReference,
        Kp: Any,
        Kd: Any,
        k0: float = 0.0,
        u_max: Any = None,
    ) -> None:
        super().__init__(model, reference, u_max)
        if not isinstance(reference, JointReference):
            raise TypeError(
                f"reference must be a pdqp_gym.references.JointReference, got {type(reference).__name__}"
            )
        if reference.n != self.n:
            raise ValueError(f"reference has {reference.n} coordinates, the robot {self.n}")
        self.Kp = Kp
        self.Kd = Kd
        self.k0 = k0

    @property
    def Kp(self) -> np.ndarray:
        """Proportional gain K_p (n × n, diagonal)."""
        return np.diag(self._kp)

    @Kp.setter
    def Kp(self, value: Any) -> None:
        self._kp = diagonal_gain(value, self.n, "Kp")

    @property
    def Kd(self) -> np.ndarray:
        """Derivative gain K_d (n × n, diagonal)."""
        return np.diag(self._kd)

    @Kd.setter
    def Kd(self, value: Any) -> None:
        self._kd = diagonal_gain(value, self.n, "Kd")

    @property
    def k0(self) -> float:
        """k0 ≥ 0 of α(e) = k0 / (1 + |e|), eq. (16)."""
        return self._k0

    @k0.setter
    def k0(self, value: float) -> None:
        self._k0 = check_k0(value)

    def errors(
        self, t: float, q: list[float], qd: list[float]
    ) -> tuple[list[float], list[float], list[float], list[float], list[float]]:
        """``(e, ė, q_d, q̇_d, q̈_d)`` of (9)–(10) with J_e = I."""
        q_d, v_d, a_d = self.reference.evaluate(t)
        e = [qi - di for qi, di in zip(q, q_d)]
        ed = [vi - di for vi, di in zip(qd, v_d)]
        return e, ed, q_d, v_d, a_d

    def V(self, e: list[float], ed: list[float], q: list[float], D: np.ndarray | None = None) -> float:
        """V(e, ė, q) = ½ eᵀK_p e + ½ ėᵀD_e ė + α(e) eᵀD_e ė of eq. (15), D_e = D(q) of the nominal model."""
        D = self.model.D(q) if D is None else D
        e_, ed_ = np.asarray(e), np.asarray(ed)
        Ded = D @ ed_
        return float(0.5 * e_ @ (np.asarray(self._kp) * e_) + 0.5 * ed_ @ Ded + alpha(e, self._k0) * e_ @ Ded)

    def pd_term(self, e: list[float], ed: list[float]) -> list[float]:
        """K_p e + K_d ė (the negative of the PD law (27))."""
        return [kp * ei + kd * edi for kp, kd, ei, edi in zip(self._kp, self._kd, e, ed)]


class PDQPController(PDController):
    """Base of the fully actuated PD-QPs: the Table III QP min |u − u_ref|² + w δ² s.t. ψ0 + ψ1 u ≤ δ,
    |u| ≤ ū.

    Subclasses provide ψ0, ψ1 and u_ref; this class solves, falls back and records diagnostics.

    Args:
        model, reference, Kp, Kd, k0, u_max: as :class:`PDController`.
        delta_weight: weight w of δ² in the cost (1000 in Table III).
        solver: ``"exact"`` (:func:`pdqp_gym.qp.solve_clf_box`) or a qpsolvers name for cross-checks.
    """

    def __init__(
        self,
        model: RobotModel,
        reference: JointReference,
        Kp: Any,
        Kd: Any,
        k0: float,
        u_max: Any = None,
        delta_weight: float = 1000.0,
        solver: str = "exact",
    ) -> None:
        super().__init__(model, reference, Kp, Kd, k0, u_max)
        self.delta_weight = check_delta_weight(delta_weight)
        self.solver = solver
        # The paper's conditions: for the model-free QP Theorem 1 with k1 = 5 c_q, c_q ≥ sup‖G‖ of (28)
        # for the model given (the robot as the controller knows it; a heavier robot needs more); for
        # the model-based QP (17) and (19) with the right model. gains.py derives both.
        if self.uses_model:
            terms, guarantee = {"k1": None, "D_max": inertia_bound(model)}, "(17) and (19)"
        else:
            c_q = gravity_bound(model)
            terms, guarantee = {"k1": 5.0 * c_q}, f"Theorem 1 with c_q = sup‖G‖ = {c_q:.4g} of {model!r}"
        check = check_gains(self._kp, self._kd, self._k0, **terms)
        if not check.ok:  # legal, but outside the paper's guarantee: say so
            warnings.warn(
                f"{type(self).__name__}: gains outside {guarantee}: {'; '.join(check.violations)}",
                stacklevel=2,
            )

    def solve_qp(self, e, ed, q, u_ref: list[float], psi1: list[float], psi0: float) -> list[float]:
        """Solve the QP for (u_ref, ψ1, ψ0), record the diagnostics, return u (or the safe action)."""
        return self.solve_clf_box_qp(u_ref, psi1, psi0, (e, ed, q))

    def qp_data(self, t: float, q, qd) -> tuple[list[float], list[float], float]:
        """``(u_ref, ψ1, ψ0)`` of the QP at a state (for tests and benchmarks)."""
        _, _, u_ref, psi1, psi0 = self.qp_terms(t, [float(v) for v in q], [float(v) for v in qd])
        return u_ref, psi1, psi0

    def qp(self, t: float, q, qd) -> ClfBoxQP:
        """The QP this controller solves at a state, as data."""
        u_ref, psi1, psi0 = self.qp_data(t, q, qd)
        return ClfBoxQP(u_ref, psi1, psi0, self.delta_weight, self._u_max)

    def qp_terms(self, t: float, q: list[float], qd: list[float]):
        """``(e, ė, u_ref, ψ1, ψ0)`` at a state."""
        raise NotImplementedError

    def _control(self, t, q, qd):
        e, ed, u_ref, psi1, psi0 = self.qp_terms(t, q, qd)
        return self.solve_qp(e, ed, q, u_ref, psi1, psi0)
