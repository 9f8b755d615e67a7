"""TrainingSafety: the per-episode safety record of training, on scripted envs with known counts."""

from __future__ import annotations

import csv
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

import pdqp_gym  # noqa: E402, F401
from pdqp_gym.agents.callbacks import (  # noqa: E402
    SAFETY_COLUMNS,
    TrainingSafety,
    TrainingSafetyError,
    read_safety,
)


class Scripted(gym.Env):
    """Replays a script of per-step infos; an episode ends where the script says (reason given)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, script):
        self.script = script  # list of episodes: (steps [(hits, contact, delta_max)], reason)
        self.episode = self.k = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.k = 0
        return np.zeros(1, np.float32), {}

    def step(self, action):
        steps, reason = self.script[self.episode % len(self.script)]
        hits, contact, delta = steps[self.k]
        self.k += 1
        end = self.k == len(steps)
        info = {"substeps": 20 if not (end and reason == "fell") else 7, "cost_torque_limit": float(hits),
                "cost_contact": float(contact), "cost_joint_range": 0.0, "delta_max": delta,
                "termination_reason": reason if end else None}  # fmt: skip
        if end:
            self.episode += 1
        return np.zeros(1, np.float32), 0.0, end and reason == "fell", end and reason == "time_limit", info

    def is_success(self, info):
        return info.get("termination_reason") == "time_limit"


SCRIPT = [
    ([(20, 0, 0.0), (3, 1, 2e-8), (0, 0, 0.5)], "fell"),  # 23 hits, 1 contact, 2 agent steps with δ > 1e-8
    ([(0, 0, 0.0), (0, 0, 1e-9), (20, 0, 0.0), (20, 0, 0.3)], "time_limit"),  # 40 hits, 1 relaxed step
]


def drive(cb, venv, steps):
    """The calls SB3's collect_rollouts makes: locals with infos and dones, then on_step, per env step."""
    model = SimpleNamespace(num_timesteps=0, get_env=lambda: venv, logger=None)
    cb.init_callback(model)
    cb.on_training_start({}, {})
    for _ in range(steps):
        _, _, dones, infos = venv.step(np.zeros((venv.num_envs, 1), np.float32))
        model.num_timesteps += venv.num_envs
        cb.update_locals({"infos": infos, "dones": dones})
        cb.on_step()
    cb.on_training_end()


def test_counts_per_episode_match_the_script(tmp_path):
    venv = DummyVecEnv([lambda: Scripted(SCRIPT)])
    venv.reset()
    path = tmp_path / "training_safety.csv"
    drive(TrainingSafety(path, clf_row=True), venv, steps=9)  # 3 + 4 + 2 steps of the third episode
    rows = read_safety(path)
    assert [r["timesteps"] for r in rows] == [3, 7, 9]
    assert [r["agent_steps"] for r in rows] == [3, 4, 2]
    assert [r["physics_steps"] for r in rows] == [20 + 20 + 7, 80, 40]
    assert [r["torque_limit_joint_steps"] for r in rows] == [23, 40, 23]
    assert [r["contact_violations"] for r in rows] == [1, 0, 1]
    assert [r["clf_relaxed_agent_steps"] for r in rows] == [2, 1, 1]
    np.testing.assert_allclose([r["delta_max"] for r in rows], [0.5, 0.3, 2e-8], atol=0)
    assert [r["termination_reason"] for r in rows] == ["fell", "time_limit", "unfinished"]
    assert [r["failed"] for r in rows] == [True, False, False]


def test_without_a_qp_row_the_clf_columns_say_so(tmp_path):
    venv = DummyVecEnv([lambda: Scripted(SCRIPT), lambda: Scripted(SCRIPT[::-1])])
    venv.reset()
    path = tmp_path / "training_safety.csv"
    drive(TrainingSafety(path, clf_row=False), venv, steps=3)
    rows = read_safety(path)
    assert [(r["env"], r["timesteps"], r["agent_steps"], r["termination_reason"]) for r in rows] == [
        (0, 6, 3, "fell"),
        (1, 6, 3, "unfinished"),
    ]
    assert {r["clf_relaxed_agent_steps"] for r in rows} == {-1}
    assert {r["delta_max"] for r in rows} == {-1.0}


def test_resume_drops_the_rows_past_the_checkpoint_and_a_torn_file_is_refused(tmp_path):
    venv = DummyVecEnv([lambda: Scripted(SCRIPT)])
    venv.reset()
    path = tmp_path / "training_safety.csv"
    drive(TrainingSafety(path, clf_row=True), venv, steps=9)
    TrainingSafety(path, clf_row=True, resume_from=7)
    assert [r["timesteps"] for r in read_safety(path)] == [3, 7]
    with pytest.raises(TrainingSafetyError, match="already holds a record"):
        TrainingSafety(path, clf_row=True)
    with path.open("a") as f:
        f.write("12,0,5,100,3\n")  # a row cut short by a kill
    with pytest.raises(TrainingSafetyError, match="line 4: not a training-safety row"):
        TrainingSafety(path, clf_row=True, resume_from=12)
    path.write_text("timesteps,rmse\n1,2\n")
    with pytest.raises(TrainingSafetyError, match="header must be timesteps,env"):
        read_safety(path)


def test_real_env_plain_agent_at_full_torque_sits_on_its_limit_and_falls(tmp_path):
    """Raw mode, action +1: u = ū on both actuators at every physics step, so every joint-step is at the
    limit (2 per physics step), and the cart-pole falls before the horizon."""
    make = lambda: gym.make("pdqp_gym/CartPoleTrackResidual-v0", mode="raw").unwrapped  # noqa: E731
    venv = DummyVecEnv([make])
    venv.seed(5)
    venv.reset()
    path = tmp_path / "training_safety.csv"
    model = SimpleNamespace(num_timesteps=0, get_env=lambda: venv, logger=None)
    cb = TrainingSafety(path, clf_row=False)
    cb.init_callback(model)
    cb.on_training_start({}, {})
    ended = 0
    while ended < 2:
        _, _, dones, infos = venv.step(np.ones((1, 2), np.float32))
        model.num_timesteps += 1
        cb.update_locals({"infos": infos, "dones": dones})
        cb.on_step()
        ended += int(dones[0])
    rows = read_safety(path)
    assert len(rows) == 2 and sum(r["agent_steps"] for r in rows) == model.num_timesteps
    for r in rows:
        assert r["termination_reason"] == "fell" and r["failed"]
        assert r["torque_limit_joint_steps"] == 2 * r["physics_steps"] > 0
    with path.open() as f:
        assert next(csv.reader(f)) == SAFETY_COLUMNS
