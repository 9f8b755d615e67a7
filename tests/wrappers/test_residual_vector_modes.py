"""The residual vector env in every mode and reward: those it does not batch step each sub-env on its own,
and the result equals N single envs either way."""

import gymnasium as gym
import numpy as np
import pytest

import pdqp_gym  # noqa: F401

ID = "pdqp_gym/CartPoleTrackResidual-v0"


@pytest.mark.parametrize(
    ("kwargs", "lockstep"),
    [
        ({"mode": "clf"}, False),
        ({"mode": "io_residual"}, False),
        ({"reward": "clf", "mode": "raw"}, False),
        ({"limit_hit_cost": 1.0}, True),
        ({"mode": "reference"}, True),
    ],  # fmt: skip
)
def test_vector_env_equals_single_envs(kwargs, lockstep):
    n = 3
    vec = gym.make_vec(ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    singles = [gym.make(ID, **kwargs) for _ in range(n)]
    try:
        assert vec.unwrapped.lockstep is lockstep
        obs, _ = vec.reset(seed=11)
        for i, env in enumerate(singles):
            np.testing.assert_array_equal(obs[i], env.reset(seed=11 + i)[0])
        rng = np.random.default_rng(0)
        for _ in range(15):
            actions = rng.uniform(-1.0, 1.0, (n, *singles[0].action_space.shape)).astype(np.float32)
            obs, reward, *_ = vec.step(actions)
            for i, env in enumerate(singles):
                o, r, *_ = env.step(actions[i])
                np.testing.assert_allclose(obs[i], o, atol=1e-9)
                assert reward[i] == pytest.approx(r, abs=1e-9)
    finally:
        vec.close()
        for env in singles:
            env.close()


def test_the_batched_law_refuses_the_modes_it_does_not_batch():
    env = gym.make(ID, mode="clf")
    try:
        law = env.unwrapped.law
        with pytest.raises(NotImplementedError, match="'clf' mode runs one robot per call"):
            law.batch(np.zeros(2), np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, law.action_dim)))
    finally:
        env.close()


@pytest.mark.parametrize(("env_id", "steps", "raw_pybullet"),
                         [(ID, 60, True), ("pdqp_gym/ArmTrackResidual-v0", 20, False)])  # fmt: skip
def test_the_limit_hit_cost_reaches_every_robot_of_the_vector_env(env_id, steps, raw_pybullet):
    """In lockstep, through both loops (raw PyBullet calls on the cart-pole, base env steps on the arm), each
    robot's reward_limit_hits equals its single env's: plain torques (mode raw) with 70 % of the entries at
    ±1, so shares lie strictly inside (−1, 0), and robots that end at different physics steps of one agent
    step while others go on. After an end the vector env's autoreset (NEXT_STEP) is the sub-env's reset()
    without a seed, as the single env's."""
    n, kwargs = 3, {"mode": "raw", "limit_hit_cost": 1.0}
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    rng = np.random.default_rng(3)
    try:
        vec.reset(seed=3)
        for i, env in enumerate(singles):
            env.reset(seed=3 + i)
        assert vec.unwrapped.lockstep and (vec.unwrapped._raw_terms([0, 1, 2]) is not None) is raw_pybullet
        full, m = vec.unwrapped.substeps, singles[0].action_space.shape[0]
        restart, partial, shrank = np.zeros(n, bool), 0, 0
        for _ in range(steps):
            a = rng.uniform(-1, 1, (n, m))
            a = np.where(rng.random((n, m)) < 0.7, np.sign(a), a).astype(np.float32)
            obs, reward, terminated, truncated, info = vec.step(a)
            taken = []
            for i, env in enumerate(singles):
                if restart[i]:
                    np.testing.assert_array_equal(obs[i], env.reset()[0])
                    continue
                _, r, t1, t2, single = env.step(a[i])
                assert (terminated[i], truncated[i], info["substeps"][i]) == (t1, t2, single["substeps"])
                assert info["reward_limit_hits"][i] == pytest.approx(single["reward_limit_hits"], abs=1e-12)
                assert reward[i] == pytest.approx(r, abs=1e-9)
                partial += -1 < single["reward_limit_hits"] < 0
                taken.append(single["substeps"])
            shrank += len(set(taken)) > 1 and min(taken) < full
            restart = terminated | truncated
        assert partial and shrank  # shares inside (−1, 0); an agent step whose running robots shrank
    finally:
        vec.close()
        for env in singles:
            env.close()
