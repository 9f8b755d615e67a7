"""Model-based PD-QP for underactuated robots: eqs. (21)–(25) and Table III (the paper's biped).

The output-space input F enters the output dynamics (23) through the projection (21)–(22):

.. math::

    B u = (\\mathbf 1 - N[(\\mathbf 1 - BB^T)N]^+) J_y^T F, \\qquad
    N = \\mathbf 1 - J_y^T (J_y D^{-1} J_y^T)^{-1} J_y D^{-1}          \\qquad (21),\\ (22)

    D_y \\ddot y = F + b_y, \\qquad D_y = (J_y D^{-1} J_y^T)^{-1}, \\qquad
    b_y = D_y(\\text{drift} - J_y D^{-1}(C\\dot q + G))                   \\qquad (23)

(with ÿ = J_y q̈ + drift; for time-parameterised outputs b_y = −C_y q̇ − G_y − D_y ∂²y_d/∂t²
− D_y J_yd q̇, which is (23) — the paper's (23) prints J_yd q̇ without the factor D_y). Since
J_y D⁻¹ N = 0, any F is reproduced exactly and the first (unactuated) row of (21) vanishes:
u = M F with M = Bᵀ(1 − N[(1 − BBᵀ)N]⁺)J_yᵀ = (J_y D⁻¹ B)⁻¹ D_y⁻¹ (the second form is what runs;
tests check they agree).

V of (24), V = ½ yᵀK_p y + ½ ẏᵀD_y ẏ + α(y) yᵀD_y ẏ with α of (16), and the QP of Table III:

.. math::

    \\min_{F,\\delta}\\ |F - F_{ref}|^2 + 1000\\,\\delta^2 \\quad\\text{s.t.}\\quad
    (\\alpha(y) y^T + \\dot y^T)\\big(K_p y + K_d \\dot y + \\tfrac12 \\dot D_y \\dot y + b_y + F\\big)
    \\le \\delta,
    \\quad |M F| \\le \\bar u

with F_ref = −K_p y − K_d ẏ (the cost (38) with the PD law (27) in the output space).

**Which formula, and why** (SPEC §2): (25) has Ḋ_y ẏ where Table III has ½ Ḋ_y ẏ, and Table III's
"+ u" is F. We follow Table III. Our derivation of V̇ along (23), s = α y + ẏ:

    V̇ = yᵀK_p ẏ + sᵀ(F + b_y) + ½ ẏᵀḊ_y ẏ + α yᵀḊ_y ẏ + α ẏᵀD_y ẏ + α̇ yᵀD_y ẏ,

so the constraint gives sᵀ(F + b_y) ≤ δ − sᵀ(K_p y + K_d ẏ + ½ Ḋ_y ẏ) and

    V̇ ≤ δ − α yᵀK_p y − α yᵀK_d ẏ − ẏᵀ(K_d − α D_y) ẏ + ½ α yᵀḊ_y ẏ + α̇ yᵀD_y ẏ,

negative definite (with δ = 0) for small k0, the analogue of (19). With (25)'s full Ḋ_y ẏ an
indefinite −½ ẏᵀḊ_y ẏ would remain. tests/baselines check this V̇ against finite differences.

Ḋ_y = −D_y (J̇_y D⁻¹ J_yᵀ + J_y D⁻¹ J̇_yᵀ − J_y D⁻¹ Ḋ D⁻¹ J_yᵀ) D_y with Ḋ = C + Cᵀ (Property 1);
J̇_y comes from the outputs (``jacobian_rate``).

The QP is a CLF row on a mapped input, :class:`pdqp_gym.qp.ClfPolytopeQP` with x = F, u = M F:
the closed form of the row alone when that F meets |M F| ≤ ū, DAQP otherwise
(:func:`pdqp_gym.qp.solve_polytope_qp`). On a solver failure the safe action is clip(M F_ref)
(the PD law mapped by (21)); at a state where J_y D⁻¹ J_yᵀ or J_y D⁻¹ B is singular, M does not
exist and the input is zero; both are flagged and counted.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg.lapack import dgesv as _dgesv
from scipy.linalg.lapack import dposv as _dposv

from pdqp_gym.baselines import clf
from pdqp_gym.baselines.base import Controller
from pdqp_gym.models import RobotModel
from pdqp_gym.qp import ClfPolytopeQP
from pdqp_gym.references import as_outputs


def projection(D: np.ndarray, J: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(1 − N[(1 − BBᵀ)N]⁺) J_yᵀ of eq. (21) with N of eq. (22), by the paper's pseudo-inverse (n × m).

    B u equals this matrix times F; its unactuated rows are zero. Reference implementation (tests).
    """
    n = D.shape[0]
    Dinv = np.linalg.inv(D)
    N = np.eye(n) - J.T @ np.linalg.inv(J @ Dinv @ J.T) @ J @ Dinv  # eq. (22)
    return (np.eye(n) - N @ np.linalg.pinv((np.eye(n) - B @ B.T) @ N)) @ J.T  # eq. (21)


class UnderactuatedModelBasedPDQP(Controller):
    """Model-based PD-QP (21)–(25) / Table III on outputs y of relative degree two.

    Args:
        model: nominal model.
        reference: ``Outputs`` with ``jacobian_rate`` (e.g. ``Biped5Outputs``) or a gait
            (``Biped5Gait``: its phase-parameterised outputs, as the paper's model-based QPs).
        Kp, Kd: diagonal output-space gains (scalar, m values or m × m diagonal) [N·m/rad, N·m·s/rad].
        k0: α(y) = k0 / (1 + |y|), eq. (16).
        u_max: torque limits [N·m] (default: the model's).
        delta_weight: weight of δ² (1000 in Table III).
        solver: ``"exact"`` (closed form, else DAQP) or a qpsolvers name.

    :meth:`terms` returns every intermediate of (21)–(25) at a state.
    """

    name = "mb_pdqp"
    has_clf = True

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
    ) -> None:
        if model is None:
            raise ValueError("the model-based PD-QP (21)–(25) needs the nominal model")
        super().__init__(model, reference, u_max)
        self.outputs = as_outputs(reference, model)
        if not callable(getattr(self.outputs, "jacobian_rate", None)):
            raise TypeError("the outputs must provide jacobian_rate(t, q, qd) (J̇_y, for Ḋ_y of (24))")
        if self.outputs.m != self.m:
            raise ValueError(
                f"(21) needs as many outputs as inputs: {self.outputs.m} outputs, {self.m} inputs"
            )
        self.gain_dim = self.m
        self.Kp = Kp
        self.Kd = Kd
        self.k0 = clf.check_k0(k0)
        self.delta_weight = clf.check_delta_weight(delta_weight)
        self.solver = solver
        self._act = list(model.actuated)
        # the actuated columns as a slice where they are contiguous (the biped's q2..q5): a view, no copy
        act = self._act
        self._act_cols = slice(act[0], act[-1] + 1) if act == list(range(act[0], act[-1] + 1)) else act
        self._fused = callable(getattr(self.outputs, "evaluate_with_rate", None))
        self._I = np.eye(self.m)

    Kp = clf.DiagonalGain()
    """Output-space proportional gain K_p (diagonal matrix) [N·m/rad]."""
    Kd = clf.DiagonalGain()
    """Output-space derivative gain K_d (diagonal matrix) [N·m·s/rad]."""

    # ------------------------------------------------------------------ the QP's data
    def terms(self, t: float, q: Any, qd: Any) -> dict[str, Any]:
        """Every quantity of (21)–(25) at a state (nominal model), by the plain formulas, as arrays."""
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        model = self.model
        y, dy, J, drift = self.outputs.evaluate(t, q, qd)
        Jd = self.outputs.jacobian_rate(t, q, qd)
        Dinv, C, G = model.Dinv(q), model.C(q, qd), model.G(q)
        JDi = J @ Dinv
        Lam_inv = JDi @ J.T  # J_y D⁻¹ J_yᵀ = D_y⁻¹
        D_y = np.linalg.inv(Lam_inv)
        b_y = D_y @ (drift - JDi @ (C @ qd + G))  # eq. (23): D_y ÿ = F + b_y
        Ddot = C + C.T  # Property 1
        Lam_inv_dot = Jd @ Dinv @ J.T + JDi @ Jd.T - JDi @ Ddot @ JDi.T
        Ddot_y = -D_y @ Lam_inv_dot @ D_y
        M = np.linalg.solve(JDi[:, self._act], Lam_inv)  # u = M F, eq. (21)
        a = clf.alpha(y, self.k0)  # α(y), eq. (16)
        s = a * y + dy
        pd = np.asarray(self._kp) * y + np.asarray(self._kd) * dy
        psi0 = float(s @ (pd + 0.5 * Ddot_y @ dy + b_y))  # Table III (½ Ḋ_y ẏ), ψ1 = sᵀ
        return {
            "y": y, "dy": dy, "J": J, "Jdot": Jd, "drift": drift, "D_y": D_y, "Ddot_y": Ddot_y, "b_y": b_y,
            "M": M, "alpha": a, "s": s, "psi0": psi0, "psi1": s, "F_ref": -pd,
        }  # fmt: skip

    def V(self, t: float, q: Any, qd: Any) -> float:
        """V(y, ẏ, q) of eq. (24) [N·m·rad]."""
        k = self.terms(t, q, qd)
        return clf.V(k["y"], k["dy"], self._kp, self.k0, k["D_y"])

    def build(self, t: float, q: list[float], qd: list[float]) -> ClfPolytopeQP:
        """Table III's QP over F, fused (matrix-vector products only; :meth:`terms` has the plain formulas).

        ½ Ḋ_y ẏ + b_y = D_y (drift − J_y D⁻¹ h − ½ (D_y⁻¹)˙ D_y ẏ), h = C q̇ + G, with
        (D_y⁻¹)˙ w = J̇_y D⁻¹ J_yᵀ w + J_y D⁻¹ J̇_yᵀ w − J_y D⁻¹ (C + Cᵀ) D⁻¹ J_yᵀ w.
        """
        q = np.array(q)
        qd = np.array(qd)
        if self._fused:
            y, dy, J, drift, Jd = self.outputs.evaluate_with_rate(t, q, qd)
        else:
            y, dy, J, drift = self.outputs.evaluate(t, q, qd)
            Jd = self.outputs.jacobian_rate(t, q, qd)
        Dinv, C, G = self.model.Dinv_C_G(q, qd)
        JDi = J @ Dinv
        Li = JDi @ J.T  # D_y⁻¹
        _, D_y, info1 = _dposv(Li, self._I)  # D_y = (J_y D⁻¹ J_yᵀ)⁻¹, eq. (23)
        _, _, M, info2 = _dgesv(JDi[:, self._act_cols], Li)  # u = (J_y D⁻¹ B)⁻¹ D_y⁻¹ F, eq. (21)
        if info1 or info2:
            raise np.linalg.LinAlgError("singular output dynamics (J_y D⁻¹ J_yᵀ or J_y D⁻¹ B)")
        # ½ Ḋ_y ẏ + b_y = D_y (drift − ½ J̇_y v − J_y D⁻¹ (h + ½ J̇_yᵀ w − ½ Ḋ v)), w = D_y ẏ,
        # v = D⁻¹ J_yᵀ w, h = C q̇ + G, Ḋ = C + Cᵀ (the docstring's (D_y⁻¹)˙ w, regrouped).
        w = D_y @ dy
        v = JDi.T @ w  # D⁻¹ symmetric
        inner = C @ qd + G + 0.5 * (Jd.T @ w - C @ v - C.T @ v)
        z = D_y @ (drift - 0.5 * (Jd @ v) - JDi @ inner)
        # Table III's row: β = ½ Ḋ_y ẏ + b_y; F_ref = u_PD (27) in the output space
        F_ref, psi1, psi0 = clf.pd_clf_row(
            y.tolist(), dy.tolist(), None, None, self._kp, self._kd, self.k0, z.tolist()
        )
        return ClfPolytopeQP(np.array(F_ref), np.array(psi1), psi0, self.delta_weight, M, None, self._u_max)
