"""Residual RL view of a pdqp_gym env: an agent at 50 Hz corrects a controller at 1 kHz.

The agent's action a ∈ [-1, 1]^m (float32; m + 1 entries in ``"clf"`` mode) becomes a residual
r = ``residual_scale`` · u_max · a [N or N·m], held for one agent period (``substeps`` physics
steps); underneath, the law of :mod:`pdqp_gym.wrappers.law` runs at every physics step on the
current state (modes ``"reference"``, ``"torque"``, ``"raw"`` on the model-free PD-QP; ``"clf"``,
Choi et al. RSS 2020, on the model-based PD-QP or IO-QP; ``"io_residual"``, Castañeda et al. L4DC
2020, on IO linearisation). With a = 0 every mode but ``"raw"`` applies exactly its controller alone
(tests/wrappers/test_residual.py and test_published_modes.py check this).

The observation (:mod:`pdqp_gym.wrappers.observation`), its scales and the tracking reward's σ
come from the env class's task facts, so the same code serves every robot.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pdqp_gym.envs.base import real_action
from pdqp_gym.envs.cost import TERMS
from pdqp_gym.wrappers.law import MODE_CONTROLLERS, ResidualLaw, check_mode, has_residual_hook, substeps_for
from pdqp_gym.wrappers.observation import observation_for

REWARDS = ("tracking", "clf")
"""The per-step reward shapes (:class:`ResidualPDQP`, "Reward")."""


def default_controller(env: gym.Env, name: str = "mf_pdqp") -> Any:
    """The registered controller ``name`` with its documented defaults for ``env``
    (``baselines.make(name, env)``; the model-free PD-QP by default)."""
    from pdqp_gym import baselines

    try:
        return baselines.make(name, env)
    except ValueError as exc:
        raise ValueError(f"the residual view needs the controller {name!r} for this env ({exc}); "
                         "pass controller=... explicitly") from None  # fmt: skip


def clf_scale(controller: Any, sigma: float) -> float:
    """V_σ = ½ σ² mean(K_p) [J]: V of (15) at an error of norm σ spread over the tracked joints, at rest
    (the CLF reward's scale; ``ValueError`` without diagonal gains K_p)."""
    kp = getattr(controller, "_kp", None)
    if not kp:
        raise ValueError(f"reward='clf' needs a PD-QP with gains K_p (the model-free PD-QP), got "
                         f"{type(controller).__name__}")  # fmt: skip
    return 0.5 * sigma * sigma * sum(kp) / len(kp)


class ResidualPDQP(gym.Env):
    """A pdqp_gym env seen by a residual agent (module docstring: modes, law).

    Composed over the base env (``self.env``) rather than derived from ``gym.Wrapper``: the
    agent-facing env is then its own ``unwrapped``, so Gymnasium's and SB3's ``check_env``
    check *these* spaces (a ``gym.Wrapper`` would be checked through to the base env's
    physical-unit torques, with a warning either way). ``self.env`` is the base env;
    :meth:`close` closes it.

    ## Action space
    ``Box(-1, 1, (m,), float32)``: the normalised residual a; r = ``residual_scale`` · u_max · a
    [N or N·m], held for 1 / ``policy_rate`` s. Out-of-range values are clipped; a wrongly shaped
    or non-finite action raises ``ValueError``.

    ## Observation space
    ``Box(-10, 10, (d,), float32)``: :mod:`pdqp_gym.wrappers.observation` (state, tracking
    error, reference acceleration and preview, phase, previous action), each entry normalised;
    ``wrapper.observation_builder.names`` lists them. The cart-pole has d = 25.

    ## Reward (per agent step, every term in ``info``)
    With ``reward="tracking"`` (default), ``reward_tracking`` = mean over the agent step's physics
    steps of exp(−|e|² / σ²) with the env's error e (``info["error"]``: configuration error on the
    cart-pole, output error on the biped), σ = ``tracking_scale``. With ``reward="clf"`` (CLF-RL:
    Li, Olkin, Yue, Ames, "CLF-RL: Control Lyapunov Function Guided Reinforcement Learning", 2025,
    whose reward is R = r_V + r_V̇ + regularisers) the tracking term is 0 and two terms built from
    the model-free PD-QP's V of (15)/(24) (nominal model) replace it, means over the physics steps:
    ``reward_clf_value`` = exp(−V / V_σ) with V_σ = ½ σ² mean(K_p) (V at an error of norm σ, at
    rest), and ``reward_clf_decrease`` = exp(−max(0, V̇ + λ V) / (λ V_σ)) − 1 ∈ (−1, 0], the
    violation of the exponential decrease V̇ ≤ −λ V, with V̇ the finite difference of V along the
    simulated motion over one physics step and λ = k0 [1/s] (α(0) of (16), the QP's own rate
    parameter). ``reward_limit`` = −``limit_cost`` × the mean over the physics steps of the
    unclipped input's excess over the limits (``ResidualLaw.excess``; 0 where a QP owns the
    limits). ``reward_limit_hits`` = −``limit_hit_cost`` × the share of the agent step's joint-steps
    with the applied input at its limit (Σ over the physics steps of the inputs at ±u_max, over
    physics steps × m; the count the evaluation's ``limit_hits`` sums), so it also charges the limit
    hits of a QP that clips. ``reward_action_rate`` = −``action_rate_cost`` · mean((a −
    a_prev)²); ``reward_failure`` = −``failure_penalty`` when the episode ends without the task
    done (the cart-pole: any termination before the horizon; the biped: anything but
    ``"step_complete"``, the horizon included), else 0; ``reward_success``, when the task ends
    early with success (the biped's touchdown), = the agent steps left to the horizon × the
    episode's mean ``reward_tracking`` so far: the episode is paid as if it went on tracking as
    well as it did, so neither an early nor a late touchdown pays for itself. The
    reward is their sum.

    ## Info
    The base env's info at the last physics step (``t``, ``q``, ``qd``, ``error``, ...), plus
    ``residual`` r [N or N·m], ``substeps`` (physics steps taken), ``sq_error_sum`` (Σ |e|² over
    them, so episode RMSE = sqrt(Σ sq_error_sum / Σ substeps), the evaluation harness's metric),
    ``limit_hit_steps`` (steps with any input at its limit), ``limit_excess`` (Σ over the physics
    steps of ``ResidualLaw.excess``), ``delta_max`` (largest CLF slack at the applied u),
    ``clf_active_steps`` and the reward terms.

    ## Arguments
    - ``env``: a pdqp_gym env (e.g. ``pdqp_gym.envs.cartpole_v0.CartPoleTrackEnv(...)``).
    - ``mode``: ``"reference"`` (default), ``"torque"``, ``"raw"``, ``"clf"`` (Choi et al., RSS
      2020) or ``"io_residual"`` (Castañeda et al., L4DC 2020); ``pdqp_gym.wrappers.law`` derives
      each. The ``"clf"`` action has m + 1 entries (the CLF row's correction and its constant).
    - ``policy_rate``: agent rate [Hz] (default 50); must divide the env's control rate.
    - ``residual_scale``: fraction of u_max per unit action (default 0.5; 1.0 in ``"raw"``); in
      ``"clf"`` mode the fraction of the row's scales.
    - ``controller``: the controller underneath, an object or a registered name (default per mode,
      ``pdqp_gym.wrappers.law.MODE_CONTROLLERS``: ``mf_pdqp``; ``mb_pdqp`` for ``"clf"``;
      ``io_linearization`` for ``"io_residual"``). The observation is built from the model-free
      PD-QP's reference in every mode, so every mode sees the same observation.
    - ``reward``: ``"tracking"`` (default) or ``"clf"`` (above).
    - ``limit_cost``: weight of ``reward_limit`` (default 1 in ``"io_residual"``, the input limits
      of Castañeda et al.'s learning problem; 0 otherwise).
    - ``limit_hit_cost``: weight of ``reward_limit_hits`` (default 0). At 1, an agent step with
      every input at its limit costs what perfect tracking pays.
    - ``previews``: look-ahead times of the reference preview [s] (default (0.02, 0.1)).
    - ``tracking_scale`` σ (default: the env class's ``error_scale``, 0.2 [m, rad] on the
      cart-pole, 0.1 rad on the biped), ``action_rate_cost`` (default 0), ``failure_penalty``
      (default 10).

    ## Version History
    - v0: initial release.
    """

    def __init__(
        self,
        env: gym.Env,
        *,
        mode: str = "reference",
        policy_rate: float = 50.0,
        residual_scale: Any = None,
        controller: Any = None,
        previews: Any = (0.02, 0.1),
        tracking_scale: float | None = None,
        action_rate_cost: float = 0.0,
        failure_penalty: float = 10.0,
        reward: str = "tracking",
        limit_cost: float | None = None,
        limit_hit_cost: float = 0.0,
    ) -> None:
        base = env.unwrapped
        self.env = env
        if not hasattr(base, "robot") or not hasattr(base, "control_dt"):
            raise TypeError(f"ResidualPDQP wraps pdqp_gym envs, got {type(base).__name__}")
        self.mode = check_mode(mode)
        self.success_reasons = tuple(base.success_reasons)
        if tracking_scale is None:
            tracking_scale = base.error_scale
        self.policy_rate = float(policy_rate)
        self.substeps = substeps_for(policy_rate, base.control_dt)
        if reward not in REWARDS:
            raise ValueError(f"unknown reward {reward!r}; valid: {', '.join(REWARDS)}")
        if limit_cost is None:
            limit_cost = 1.0 if mode == "io_residual" else 0.0
        for name, value in (("tracking_scale", tracking_scale), ("action_rate_cost", action_rate_cost),
                            ("failure_penalty", failure_penalty), ("limit_cost", limit_cost),
                            ("limit_hit_cost", limit_hit_cost)):  # fmt: skip
            if not (math.isfinite(value) and value >= 0) or (name == "tracking_scale" and value == 0):
                raise ValueError(f"{name} must be finite and "
                                 f"{'> 0' if name == 'tracking_scale' else '>= 0'}, "
                                 f"got {value!r}")  # fmt: skip
        if controller is None:  # "raw" does not call it, but observes its reference like the others
            controller = MODE_CONTROLLERS[mode]
        if isinstance(controller, str):
            controller = default_controller(env, controller)
        # The observation and the CLF reward use the model-free PD-QP (its reference and V) in every
        # mode; the QP-based modes on mf_pdqp use their own controller (a user's gains).
        observer = controller if mode in ("reference", "torque", "raw") else default_controller(env)
        if mode == "reference" and not has_residual_hook(controller):
            raise ValueError(
                f"mode 'reference' needs a controller with the residual hook ctrl(t, q, qd, u_ref_offset=r) "
                f"({type(controller).__name__} has none); use mode='torque' or add the hook"
            )
        self.controller = controller
        if residual_scale is None:
            residual_scale = 1.0 if mode == "raw" else 0.5
        self.law = ResidualLaw(controller, mode, base.u_max, residual_scale)
        self.observer = observer
        self.observation_builder = observation_for(env, observer, previews, action_dim=self.law.action_dim)
        self.tracking_scale = float(tracking_scale)
        self.action_rate_cost = float(action_rate_cost)
        self.failure_penalty = float(failure_penalty)
        self.reward_shape = reward
        self.limit_cost = float(limit_cost)
        self.limit_hit_cost = float(limit_hit_cost)
        if reward == "clf":
            self._V_sigma = clf_scale(observer, self.tracking_scale)
            self._clf_rate = float(getattr(observer, "k0", 0.0))
            if not self._clf_rate > 0:
                raise ValueError("reward='clf' needs k0 > 0 (the decrease rate λ = k0)")
        self.m = base.m
        self.action_dim = self.law.action_dim
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.action_dim,), dtype=np.float32)
        self.observation_space = self.observation_builder.space
        self.metadata = {**base.metadata, "render_fps": int(round(self.policy_rate))}
        self.render_mode = base.render_mode
        self._inv_sigma2 = 1.0 / (self.tracking_scale * self.tracking_scale)
        self._prev_action = [0.0] * self.action_dim
        self._tracking_sum, self._agent_steps = 0.0, 0
        self._state: tuple[float, Any, Any] = (0.0, None, None)
        self._V_prev = math.nan

    @property
    def base_env(self) -> Any:
        """The pdqp_gym env underneath (unwrapped)."""
        return self.env.unwrapped

    def is_success(self, info: dict[str, Any]) -> bool:
        """Whether the episode that ended with ``info`` did the base env's task (its ``is_success``)."""
        return self.env.unwrapped.is_success(info)

    def render(self):
        return self.env.render()

    def close(self) -> None:
        self.env.close()

    # ------------------------------------------------------------------ configuration
    def config(self) -> dict[str, Any]:
        """Everything that defines this view (saved with a trained agent, checked when it loads)."""
        base = self.env.unwrapped
        ctrl = self.controller
        return {
            "robot": base.robot,
            "mode": self.mode,
            "policy_rate": self.policy_rate,
            "substeps": self.substeps,
            "control_dt": base.control_dt,
            "residual_scale": self.law.residual_scale,
            "u_max": self.law.u_max,
            "previews": self.observation_builder.previews,
            "observation": self.observation_builder.config(),
            "tracking_scale": self.tracking_scale,
            "action_rate_cost": self.action_rate_cost,
            "failure_penalty": self.failure_penalty,
            "reward": self.reward_shape,
            "limit_cost": self.limit_cost,
            "limit_hit_cost": self.limit_hit_cost,
            "action_dim": self.action_dim,
            "success_reasons": list(self.success_reasons),
            "controller": None if ctrl is None else ctrl.parameters(),
            "reference": repr(self.observation_builder.reference),
        }

    # ------------------------------------------------------------------ Gymnasium API
    def _check_action(self, action: Any) -> list[float]:
        arr = real_action(action, self.action_dim, "values in [-1, 1]")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"Action must be finite, got {arr.tolist()} (NaN or inf)")
        return np.clip(arr, -1.0, 1.0).tolist()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        _, info = self.env.reset(seed=seed, options=options)
        if self.controller is not None:
            self.controller.reset()
        if self.observer is not self.controller:
            self.observer.reset()
        self._prev_action = [0.0] * self.action_dim
        self._tracking_sum, self._agent_steps = 0.0, 0
        self._state = (info["t"], info["q"], info["qd"])
        if self.reward_shape == "clf":
            self._V_prev = self._V(info["t"], info["q"], info["qd"])
        obs = self.observation_builder(info["t"], info["q"], info["qd"], self._prev_action)
        return obs, _rename_base_rewards(info)

    def step(self, action: Any):
        a, r = self.begin_step(action)
        law, env = self.law, self.env
        t, q, qd = self._state
        acc = AgentStep(self._inv_sigma2)
        terminated = truncated = False
        info: dict[str, Any] = {}
        clf = self.reward_shape == "clf"
        for _ in range(self.substeps):
            u = law(t, q, qd, r)
            _, _, terminated, truncated, info = env.step(u)
            acc.add(info, law.delta, law.clf_active)
            acc.excess += law.excess
            if clf:
                v, dv = self._clf_terms(info["t"] - t, info["t"], info["q"], info["qd"])
                acc.clf_value += v
                acc.clf_decrease += dv
            t, q, qd = info["t"], info["q"], info["qd"]
            if terminated or truncated:
                break
        return self.end_step(a, r, acc, terminated, truncated, info)

    def begin_step(self, action: Any) -> tuple[list[float], list[float]]:
        """``(a, r)``: the checked, clipped action and its residual [N or N·m] (:meth:`step`'s first part)."""
        a = self._check_action(action)
        if self._state[1] is None:
            raise gym.error.ResetNeeded("Cannot call env.step() before calling env.reset()")
        return a, self.law.residual(a)

    def end_step(self, a: list[float], r: list[float], acc: AgentStep, terminated: bool, truncated: bool,
                 info: dict[str, Any]):  # fmt: skip
        """The agent step's ``(obs, reward, terminated, truncated, info)`` once its physics steps ran
        (``acc``; ``info`` is the base env's at the last one): the last part of :meth:`step`."""
        t, q, qd = info["t"], info["q"], info["qd"]
        self._state = (t, q, qd)
        k = acc.k
        clf = self.reward_shape == "clf"
        reward_tracking = 0.0 if clf else acc.tracking / k
        reward_clf_value, reward_clf_decrease = acc.clf_value / k, acc.clf_decrease / k
        reward_limit = -self.limit_cost * acc.excess / k
        reward_limit_hits = -self.limit_hit_cost * acc.hit_joints / (k * self.m)
        rate = sum((x - y) ** 2 for x, y in zip(a, self._prev_action)) / self.m
        reward_rate = -self.action_rate_cost * rate
        ended = terminated or truncated
        done_ok = ended and self.is_success(info)
        reward_failure = -self.failure_penalty if ended and not done_ok else 0.0
        self._tracking_sum += reward_tracking + reward_clf_value + reward_clf_decrease
        self._agent_steps += 1
        # Early success (the biped's touchdown): the agent steps left to the horizon, each paid the
        # episode's mean tracking reward so far (timing-neutral).
        base = self.env.unwrapped
        left = (base.max_steps - base._steps) / self.substeps if done_ok and terminated else 0.0
        reward_success = float(left * self._tracking_sum / self._agent_steps)
        self._prev_action = a
        obs = self.observation_builder(t, q, qd, a)
        info = _rename_base_rewards(info)
        info.update(acc.costs)  # the safety cost of the agent step: summed over its physics steps
        info.update(
            residual=np.array(r),
            substeps=k,
            sq_error_sum=acc.sq_sum,
            limit_hit_steps=acc.hits,
            limit_excess=acc.excess,
            delta_max=acc.delta_max,
            clf_active_steps=acc.active,
            reward_tracking=reward_tracking,
            reward_clf_value=reward_clf_value,
            reward_clf_decrease=reward_clf_decrease,
            reward_limit=reward_limit,
            reward_limit_hits=reward_limit_hits,
            reward_action_rate=reward_rate,
            reward_failure=reward_failure,
            reward_success=reward_success,
        )
        reward = (reward_tracking + reward_clf_value + reward_clf_decrease + reward_limit + reward_limit_hits
                  + reward_rate + reward_failure + reward_success)  # fmt: skip
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ the CLF reward
    def _V(self, t: float, q: Any, qd: Any) -> float:
        """The model-free PD-QP's V at a state (NaN where it cannot be evaluated)."""
        try:
            return float(self.observer.V(t, q, qd))
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            return math.nan

    def _clf_terms(self, dt: float, t: float, q: Any, qd: Any) -> tuple[float, float]:
        """``(exp(−V/V_σ), exp(−max(0, V̇ + λV)/(λ V_σ)) − 1)`` at the state after a physics step of dt [s]."""
        V = self._V(t, q, qd)
        V_prev, self._V_prev = self._V_prev, V
        if not math.isfinite(V):
            return 0.0, -1.0
        value = math.exp(-V / self._V_sigma)
        if not (math.isfinite(V_prev) and dt > 0):
            return value, 0.0
        lam = self._clf_rate
        violation = max(0.0, (V - V_prev) / dt + lam * V)  # V̇ + λ V, V̇ by finite difference
        return value, math.exp(-violation / (lam * self._V_sigma)) - 1.0


COST_KEYS = (*TERMS, "cost")
"""The safety cost and its terms (``pdqp_gym.envs.cost``), summed over an agent step's physics steps."""


class AgentStep:
    """The sums over one agent step's physics steps that :meth:`ResidualPDQP.end_step` reports."""

    __slots__ = ("inv_sigma2", "k", "tracking", "sq_sum", "delta_max", "hits", "hit_joints", "active",
                 "costs", "excess", "clf_value", "clf_decrease")  # fmt: skip

    def __init__(self, inv_sigma2: float) -> None:
        self.inv_sigma2 = inv_sigma2
        self.k = self.hits = self.hit_joints = self.active = 0
        self.tracking = self.sq_sum = self.delta_max = 0.0
        self.costs = dict.fromkeys(COST_KEYS, 0.0)
        self.excess = self.clf_value = self.clf_decrease = 0.0  # io_residual's limit excess, the CLF reward

    def add(self, info: dict[str, Any], delta: float, clf_active: bool) -> None:
        """One physics step: the base env's ``info`` after it, the law's δ and CLF flag before it."""
        e = info["error"]
        e2 = float(e @ e)
        self.k += 1
        self.sq_sum += e2
        self.tracking += math.exp(-e2 * self.inv_sigma2) if math.isfinite(e2) else 0.0
        hit = info["limit_hit"]
        self.hits += bool(hit.any())
        self.hit_joints += int(hit.sum())
        self.active += bool(clf_active)
        if delta > self.delta_max or math.isnan(delta):
            self.delta_max = delta
        costs = self.costs
        for key in COST_KEYS:
            costs[key] += info[key]


def _rename_base_rewards(info: dict[str, Any]) -> dict[str, Any]:
    """The base env's ``reward_*`` terms as ``base_reward_*``: they do not sum to this reward."""
    return {(f"base_{k}" if k.startswith("reward_") else k): v for k, v in info.items()}
