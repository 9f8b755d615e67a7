"""``pdqp_gym/Biped5Step-v1``: one step of the 5-DOF planar biped on the gait designed for it."""

from __future__ import annotations

import math

import numpy as np

from pdqp_gym.envs.base import MassScale
from pdqp_gym.envs.biped5_step_v0 import TRACKING_SCALE, Biped5StepEnv
from pdqp_gym.references import Biped5Gait, default_gait
from pdqp_gym.references.biped5_outputs import Biped5Outputs


class Biped5StepV1Env(Biped5StepEnv):
    """One step of the planar 5-DOF biped with a pinned point foot, tracking (39)–(40).

    .. note:: Superseded by ``pdqp_gym/Biped5Step-v2`` (:mod:`pdqp_gym.envs.biped5_step_v2`). v1 kept
       for reproducibility (the shipped agents were trained on it); like v0 it counts physically
       impossible steps as successes (a pin that pulls, a kinematic touchdown that accepts flung legs),
       and its gait is not periodic. v2 checks the contact, the step and the impact.

    As ``Biped5Step-v0`` (action space, terminations, arguments: see
    :class:`pdqp_gym.envs.biped5_step_v0.Biped5StepEnv`), with two differences:

    - the default gait is the one designed for this robot (``pdqp_gym.references.default_gait()``,
      made by ``python -m pdqp_gym.references.design_gait``): a 0.25 m step in 0.40 s that the
      nominal model walks with at most 2.1 N·m (docs/biped_gait.md);
    - the output error is **phase-parameterised**, as the model-based QPs regulate it:
      y = y_a(q) − y_d(τ(q)) (4) [rad] with τ(q) = (δp_hip(q) − p_hip0) / v_hip of (41), ẏ = J_y q̇
      (4) [rad/s]. It depends on the state only and is zero along the gait's nominal step, whatever
      the timing. (v0's y_a(q) − y_d(t) is not: along this gait's nominal step τ(q(t)) − t reaches
      22 ms, which alone makes it 0.06 rad RMS.) It is ``info["error"]``, ``info["error_rate"]``,
      the observation's y, ẏ entries and the tracking reward's y; the time-parameterised pair is
      in ``info["error_time"]``, ``info["error_rate_time"]``, and ``info["tau"]`` = τ(q) [s].

    ## Starting state
    The gait's (q0, q̇0), at which y = ẏ = 0 and the swing foot is on the ground 0.25 m behind the
    stance foot, plus U(± ``init_noise``) on every coordinate (default 0.01 rad and rad/s).

    ## Version History
    - v1: the designed gait; phase-parameterised error (observation, reward, ``info["error"]``);
      ``error_time``, ``error_rate_time`` and ``tau`` in ``info``.
    - v0: initial release (placeholder gait).
    """

    def __init__(
        self,
        *,
        gait: Biped5Gait | None = None,
        mass_scale: MassScale = 1.0,
        frame_skip: int = 1,
        time_step: float = 1e-3,
        horizon: float | None = None,
        init_noise: float = 0.01,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
    ) -> None:
        super().__init__(
            gait=default_gait() if gait is None else gait,
            mass_scale=mass_scale, frame_skip=frame_skip, time_step=time_step, horizon=horizon,
            init_noise=init_noise, render_mode=render_mode, render_width=render_width,
            render_height=render_height,
        )  # fmt: skip
        self._phase_outputs = Biped5Outputs(self.model, self.gait, "phase")

    def _evaluate(self, u, hits):
        obs, reward, terminated, reason, info = super()._evaluate(u, hits)
        if reason == "nan":
            info["error_time"], info["error_rate_time"] = info["error"], info["error_rate"]
            info["tau"] = 0.0
            return obs, reward, terminated, reason, info
        q, qd = np.array(self._q), np.array(self._qd)
        y, dy, _, _ = self._phase_outputs.evaluate(0.0, q, qd)
        info["error_time"], info["error_rate_time"] = info["error"], info["error_rate"]
        info["error"], info["error_rate"] = y, dy
        info["tau"] = self._phase_outputs.tau(0.0, q)
        obs[10:14], obs[14:18] = y, dy
        tracking = math.exp(-float(y @ y) / (TRACKING_SCALE * TRACKING_SCALE))
        reward += tracking - info["reward_tracking"]
        info["reward_tracking"] = tracking
        return obs, reward, terminated, reason, info
