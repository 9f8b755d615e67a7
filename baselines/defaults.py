"""Documented default parameters of every controller, per robot (and per named gait where the biped's
walking gait has its own), fixed before looking at results.

Cart-pole (both envs), chosen from the nominal model before any closed-loop run:

- ``Kp = 100·I``, ``Kd = 20·I`` [N/m, N·m/rad; N·s/m, N·m·s/rad]. The PD law (27) linearised at the
  upright with the right model has real pole modes at −18.8 and −6.0 s⁻¹ and a cart mode at
  4.0 rad/s, ζ = 0.40; with the inertia tripled, 5.4 rad/s (ζ = 0.76) and 2.3 rad/s (ζ = 0.24:
  the paper's "larger oscillations"). PD needs K_p,θ > 3 m2 g l = 29.4 N·m/rad to hold the pole
  at × 3. A unit error asks for 100 N or N·m, the torque limit, so the limits bind for initial
  errors beyond ~1.
- ``k0 = 1.0``: inside the model-based PD-QP's bounds for the nominal cart-pole, (17)
  k0 ≤ √(‖K_p‖/‖D‖) ≈ 4.0 and (19)'s K_d − α D ≻ 0: α ≤ k0 < k_d/‖D‖ ≈ 3.2.
- **These gains do not meet Theorem 1** (the model-free PD-QP's guarantee). It needs
  k_d > k1 = 5 c_q with c_q ≥ sup‖G‖ of (28) for the *true* robot: c_q = m2 g l = 9.81 N·m nominal,
  29.4 N·m at mass scale 3, so k1 = 49.05 and 147.15, while K_d = 20 (with k1 = 0, which describes
  a robot without gravity, the condition would read k0 < k_p/k_d = 5). They were chosen before any
  closed-loop run and are kept: the PD-QPs converge with them (docs/results.md). Documented here,
  they build without a warning through ``pdqp_gym.baselines.make``; gains outside Theorem 1 that a
  user gives (by hand, or as overrides of K_p, K_d, k0) raise ``pdqp_gym.baselines.GuaranteeWarning``.
  Gains that meet (H1) and (H2) for true mass scales up to 3, from Remark 1 with ε = 10: K_p = 100,
  K_d = 157.15, k0 = 0.0202 (``pdqp_gym.baselines.gains.theorem1_gains``); what they do:
  docs/results.md. ``pdqp_gym.baselines.gains`` computes every bound.
- ``delta_weight = 1000`` (Table III); ``u_max`` = the URDF's 100 N, 100 N·m (the paper's).
- PD + gravity (20) uses the PD gains; IO linearisation (37): μ = −K_p y − K_d ẏ with
  K_p = 100 s⁻², K_d = 20 s⁻¹ (critically damped ÿ = μ at ω = 10 rad/s).
- IO-QP: ε = 0.1 s (the common RES-CLF choice), Q = I: γ = 1/(λmax(P) ε) = 3.66 s⁻¹.
- Robust IO-QP: the IO-QP's ε and Q with bounds Δ̄1, Δ̄2 from :data:`ROBUST_BOUNDS_CARTPOLE`,
  computed by :func:`cartpole_robust_bounds` for a true mass scale in [1, 3] (the error the
  paper studies) over the states |x| ≤ 2 m, |θ| ≤ 1 rad, |ẋ|, |θ̇| ≤ 3 (m or rad)/s of both
  tasks (regulation, and tracking the default reference, whose q̈_d enters Δ1).
"""

from __future__ import annotations

# Δ̄1 [m/s², rad/s²] and Δ̄2 (diagonal; the off-diagonal terms are 0 for a uniform mass scale),
# rounded up; tests/baselines/test_io_qps.py recomputes them with cartpole_robust_bounds().
ROBUST_BOUNDS_CARTPOLE = {"delta1_bar": [1.35, 7.76], "delta2_bar": [[0.667, 0.0], [0.0, 0.667]]}

CARTPOLE: dict[str, dict] = {
    "pd": {"Kp": 100.0, "Kd": 20.0},
    "pd_gravity": {"Kp": 100.0, "Kd": 20.0},
    "io_linearization": {"Kp": 100.0, "Kd": 20.0},
    "io_qp": {"eps": 0.1, "delta_weight": 1000.0},
    "robust_io_qp": {"eps": 0.1, "delta_weight": 1000.0, **ROBUST_BOUNDS_CARTPOLE},
    "mb_pdqp": {"Kp": 100.0, "Kd": 20.0, "k0": 1.0, "delta_weight": 1000.0},
    "mf_pdqp": {"Kp": 100.0, "Kd": 20.0, "k0": 1.0, "delta_weight": 1000.0},
}

# Biped5 (Biped5Step-v1 and its designed gait; docs/biped_results.md), fixed before any closed-loop run.
# One bandwidth ω = 100 rad/s, ζ = 1 for all four controllers (pdqp_gym.baselines.biped5_gains); ω is
# what the 1 kHz loop supports with margin: dt·λmax(A K_d) = 2ω dt λmax(D̄^½ A D̄^½) ≤ 0.66 along the
# nominal step, a third of the explicit-damping limit 2 (docs/biped_results.md, "Setup"):
# PD-QPs K_p = ω² D̄, K_d = 2ω D̄ with D̄ the nominal apparent inertia at the gait's start q0
# (1/(A)_ii for the input-to-acceleration map A),
#   model-based: D̄_y = 1 / diag(J_y D⁻¹ J_yᵀ)(q0) on the phase outputs (39) [kg·m²],
#   model-free:  D̄_a = 1 / diag(Bᵀ D⁻¹ B)(q0) on the actuated joints (35) [kg·m²],
# k0 = ω/4 = 25 s⁻¹, inside (17), (19) and Λ of (32) with k1 = 0 (k0 < k_p/k_d = ω/2) (k0_bounds); Theorem
# 1 covers only fully actuated robots, so for the biped these are the paper's conditions, not a guarantee;
# IO-QPs ε = 1/ω = 0.01 s (the RES-CLF's LQR loop ÿ = −y/ε² − √3 ẏ/ε has the same bandwidth), Q = I;
# IO linearisation (37) on the phase outputs μ = −K_p y − K_d ẏ with K_p = ω² [1/s²], K_d = 2ω [1/s] (ÿ = μ
# critically damped at ω, the rule of the arm's; the base of the io_residual mode);
# robust IO-QP bounds from biped5_robust_bounds() (true mass scale in [1, 3], rounded up).
# tests/baselines/test_biped_defaults.py recomputes every number here.
BIPED5_OMEGA = 100.0
BIPED5_D_Y = [0.0285657, 0.00496301, 0.00209401, 0.0289439]
BIPED5_D_A = [0.00510847, 0.00700337, 0.00656773, 0.00241341]
ROBUST_BOUNDS_BIPED5 = {
    "delta1_bar": [97.67, 67.73, 229.22, 84.93],
    "delta2_bar": [
        [0.667, 0.0, 0.0, 0.0],
        [0.0, 0.667, 0.0, 0.0],
        [0.0, 0.0, 0.667, 0.0],
        [0.0, 0.0, 0.0, 0.667],
    ],
}


def _pd_gains(d: list[float], omega: float = BIPED5_OMEGA) -> dict:
    return {"Kp": [omega**2 * v for v in d], "Kd": [2.0 * omega * v for v in d], "k0": omega / 4.0}


BIPED5_IO_LINEARIZATION = {"Kp": BIPED5_OMEGA**2, "Kd": 2.0 * BIPED5_OMEGA}
BIPED5: dict[str, dict] = {
    "io_linearization": dict(BIPED5_IO_LINEARIZATION),
    "io_qp": {"eps": 1.0 / BIPED5_OMEGA, "delta_weight": 1000.0},
    "robust_io_qp": {"eps": 1.0 / BIPED5_OMEGA, "delta_weight": 1000.0, **ROBUST_BOUNDS_BIPED5},
    "mb_pdqp": {**_pd_gains(BIPED5_D_Y), "delta_weight": 1000.0},
    "mf_pdqp": {**_pd_gains(BIPED5_D_A), "delta_weight": 1000.0},
}

# Biped5 on the periodic walking gait (its name "walking"; the default of Biped5Step-v2 and Biped5Walk-v0;
# docs/biped_walk.md): the same rule on that gait, fixed before any closed-loop run on it. D̄ at the
# walking gait's q0; damping margin dt·λmax(A K_d) ≤ 0.55 (model-based) and 0.56 (model-free) along its
# step; robust bounds from biped5_robust_bounds(gait=walking_gait()), rounded up. test_biped_defaults.py
# recomputes them. The model-free PD-QP runs its references on the step clock (they restart at each
# touchdown).
BIPED5_WALK_D_Y = [0.0277019, 0.0052851, 0.00186, 0.022871]
BIPED5_WALK_D_A = [0.0052509, 0.0076758, 0.0070151, 0.0022526]
ROBUST_BOUNDS_BIPED5_WALK = {
    "delta1_bar": [66.35, 47.71, 122.54, 40.46],
    "delta2_bar": ROBUST_BOUNDS_BIPED5["delta2_bar"],
}
BIPED5_WALK: dict[str, dict] = {
    "io_linearization": dict(BIPED5_IO_LINEARIZATION),
    "io_qp": BIPED5["io_qp"],
    "robust_io_qp": {"eps": 1.0 / BIPED5_OMEGA, "delta_weight": 1000.0, **ROBUST_BOUNDS_BIPED5_WALK},
    "mb_pdqp": {**_pd_gains(BIPED5_WALK_D_Y), "delta_weight": 1000.0},
    "mf_pdqp": {**_pd_gains(BIPED5_WALK_D_A), "delta_weight": 1000.0, "step_clock": True},
}


# Panda (ArmTrack-v0 and its default reference, ARM_TRACK_REFERENCE), fixed before any closed-loop run
# (docs/arm_results.md, "Setup"). One bandwidth ω = 50 rad/s, ζ = 1 (pdqp_gym.baselines.joint_gains):
# K_p = ω² D̄, K_d = 2ω D̄ with D̄ = 1 / diag(D⁻¹(o)) the nominal apparent inertia at the reference's centre
# pose o, the configuration the arm moves about [kg·m²] (the biped's rule, at its gait's start). ω is what
# the 1 kHz loop supports with the biped's margin: dt·λmax(D⁻¹K_d) ≤ 0.58 along the reference (the biped's
# ≤ 0.66; explicit damping is unstable at 2); the coupled arm's linearised PD modes then run from 8.0 to
# 120 rad/s, the slowest 2.6× the reference's fastest 3.1 rad/s.
# k0 = 1 s⁻¹: inside the exact diagonal-gain bounds along the reference, V of (15) positive definite for
# k0 < 8.03 and (19)'s K_d − α D ≻ 0 for k0 < 2.58 (joint_gains.gain_report; the scalar forms the
# constructors check, √(min K_p / sup‖D‖) and min K_d / sup‖D‖ over all configurations, are far more
# conservative: a constructor called by hand warns, make() builds these defaults without a warning).
# Theorem 1 needs k_d > 5 sup‖G‖ ≈ 306 N·m·s/rad; these K_d (0.62 to 92) are outside it, as for the other
# robots. PD, PD + gravity use the same K_p, K_d; IO linearisation
# μ = −ω² y − 2ω ẏ; the IO-QPs ε = 1/ω = 0.02 s, Q = I; robust IO-QP bounds from panda_robust_bounds()
# for a true mass scale in [1, 3] (the other robots' error model). A payload is outside that model: its
# Δ2 has off-diagonal entries up to 2.85 at 3 kg (the wrist sees the load through the coupling), and
# bounds ≥ 1 would leave the robust row unsatisfiable. tests/baselines/test_arm_defaults.py recomputes
# every number here.
PANDA_OMEGA = 50.0
PANDA_D = [0.129158, 0.920326, 0.074939, 0.214895, 0.025465, 0.026558, 0.006245]
PANDA_K0 = 1.0
ROBUST_BOUNDS_PANDA = {
    "delta1_bar": [9.20, 23.84, 8.92, 26.10, 14.66, 28.45, 14.08],
    "delta2_bar": [0.667] * 7,
}
_PANDA_PD = {"Kp": [PANDA_OMEGA**2 * v for v in PANDA_D], "Kd": [2.0 * PANDA_OMEGA * v for v in PANDA_D]}
PANDA: dict[str, dict] = {
    "pd": dict(_PANDA_PD),
    "pd_gravity": dict(_PANDA_PD),
    "io_linearization": {"Kp": PANDA_OMEGA**2, "Kd": 2.0 * PANDA_OMEGA},
    "io_qp": {"eps": 1.0 / PANDA_OMEGA, "delta_weight": 1000.0},
    "robust_io_qp": {"eps": 1.0 / PANDA_OMEGA, "delta_weight": 1000.0, **ROBUST_BOUNDS_PANDA},
    "mb_pdqp": {**_PANDA_PD, "k0": PANDA_K0, "delta_weight": 1000.0},
    "mf_pdqp": {**_PANDA_PD, "k0": PANDA_K0, "delta_weight": 1000.0},
}

DEFAULTS: dict[str, dict[str, dict]] = {"cartpole": CARTPOLE, "biped5": BIPED5, "panda": PANDA}
"""The documented defaults per robot and controller."""

REFERENCE_DEFAULTS: dict[str, dict[str, dict[str, dict]]] = {"biped5": {"walking": BIPED5_WALK}}
"""Defaults fixed for a named reference, per robot: ``{robot: {reference.name: {controller: parameters}}}``.
They replace the robot's when the env's reference has that name (``pdqp_gym.baselines.make``); any other
gait of the biped gets :data:`BIPED5`."""


def cartpole_robust_bounds(s_max: float = 3.0, points: int = 5) -> tuple[list[float], list[list[float]]]:
    """Δ̄1, Δ̄2 of the robust IO-QP for both cart-pole tasks and true mass scales in [1, s_max].

    Element-wise maxima of |Δ1|, |Δ2| over the scales ``linspace(1, s_max, 5)`` and a ``points``⁴ grid of
    states |x| ≤ 2 m, |θ| ≤ 1 rad, |ẋ|, |θ̇| ≤ 3 (m or rad)/s, for regulation (q_d = 0) and for tracking
    the default CartPoleTrack reference at 9 times over its 4 s period (Δ1 contains (1 − 1/s) q̈_d).
    """
    import itertools

    import numpy as np

    from pdqp_gym.baselines.robust_io_qp import bounds_for_mass_scale
    from pdqp_gym.references import DEFAULT_TRACK_REFERENCE, Constant, JointOutputs

    grid = [np.linspace(-h, h, points) for h in (2.0, 1.0, 3.0, 3.0)]
    box = [(np.array(x[:2]), np.array(x[2:])) for x in itertools.product(*grid)]
    scales = np.linspace(1.0, s_max, 5)
    regulate = JointOutputs(Constant([0.0, 0.0]), 2)
    track = JointOutputs(DEFAULT_TRACK_REFERENCE, 2)
    d1, d2 = bounds_for_mass_scale("cartpole", regulate, scales, [(0.0, q, qd) for q, qd in box])
    times = np.linspace(0.0, 4.0, 9)
    t1, t2 = bounds_for_mass_scale("cartpole", track, scales, [(t, q, qd) for t in times for q, qd in box])
    return np.maximum(d1, t1).tolist(), np.maximum(d2, t2).tolist()


def biped5_robust_bounds(
    s_max: float = 3.0, every: float = 0.01, perturbed: int = 4, seed: int = 0, gait=None
):
    """Δ̄1, Δ̄2 of the robust IO-QP for a biped gait's step (default: the one-step gait) and true mass
    scales in [1, s_max].

    Element-wise maxima of |Δ1|, |Δ2| (phase-parameterised outputs) over the nominal closed-loop step
    sampled every ``every`` seconds, each sample also with ``perturbed`` seeded perturbations
    U(±0.05 rad, ±0.5 rad/s), and the scales ``linspace(1, s_max, 5)``.
    """
    import numpy as np

    from pdqp_gym.baselines.robust_io_qp import bounds_for_mass_scale
    from pdqp_gym.models import load
    from pdqp_gym.references import default_gait
    from pdqp_gym.references.nominal_step import simulate

    model, gait = load("biped5"), default_gait() if gait is None else gait
    outputs = gait.outputs(model, "phase")
    step = simulate(model, outputs, gait.q0, gait.qd0, gait.duration, every)
    rng = np.random.default_rng(seed)
    states = []
    for t, q, qd in zip(step.t, step.q, step.qd):
        states.append((t, q, qd))
        for _ in range(perturbed):
            states.append((t, q + rng.uniform(-0.05, 0.05, 5), qd + rng.uniform(-0.5, 0.5, 5)))
    d1, d2 = bounds_for_mass_scale("biped5", outputs, np.linspace(1.0, s_max, 5), states)
    return d1.tolist(), d2.tolist()


def panda_robust_bounds(s_max: float = 3.0, every: float = 0.05, perturbed: int = 2, seed: int = 0):
    """Δ̄1, Δ̄2 of the robust IO-QP for the arm's default reference and true mass scales in [1, s_max].

    Element-wise maxima of |Δ1|, |Δ2| over the reference sampled every ``every`` seconds of its 20 s
    period, each sample also with ``perturbed`` seeded perturbations U(±0.05 rad, ±0.5 rad/s), and the
    scales ``linspace(1, s_max, 5)``.
    """
    import numpy as np

    from pdqp_gym.baselines.robust_io_qp import bounds_for_mass_scale
    from pdqp_gym.references import ARM_TRACK_REFERENCE, JointOutputs

    rng = np.random.default_rng(seed)
    states = []
    for t in np.arange(0.0, 20.0, every):
        q, qd, _ = ARM_TRACK_REFERENCE.arrays(t)
        states.append((t, q, qd))
        states += [
            (t, q + rng.uniform(-0.05, 0.05, 7), qd + rng.uniform(-0.5, 0.5, 7)) for _ in range(perturbed)
        ]
    outputs = JointOutputs(ARM_TRACK_REFERENCE, 7)
    d1, d2 = bounds_for_mass_scale("panda", outputs, np.linspace(1.0, s_max, 5), states)
    return d1.tolist(), d2.tolist()
