"""Native vector envs: the same arrays as Gymnasium's SyncVectorEnv and as N single envs.

Gymnasium 1.4 ships no checker for vector envs (``gymnasium.utils.env_checker`` checks single envs);
its reference implementation, ``SyncVectorEnv`` over ``gym.make``, is the yardstick here: every array
of every step equal (``np.testing.assert_equal``, which also treats NaN as equal to NaN; the biped's
``ground_reaction`` is NaN while no foot touches).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from pdqp_gym.envs.vector import PDQPVectorEnv
from pdqp_gym.wrappers import ResidualPDQPVectorEnv

pytestmark = pytest.mark.filterwarnings("ignore:.*is out of date.*:DeprecationWarning")

# Short horizons, so that every run crosses several autoresets.
CASES = {
    "pdqp_gym/CartPole-v0": {"horizon": 0.005},
    "pdqp_gym/CartPoleTrack-v0": {"horizon": 0.005, "mass_scale": (1.0, 3.0)},
    "pdqp_gym/CartPoleTrackResidual-v0": {"horizon": 0.1},
    "pdqp_gym/CartPoleTrackResidual-v0@batched": {"horizon": 0.1, "batch_rows": 1},
    "pdqp_gym/Biped5Step-v1": {"horizon": 0.005},
    "pdqp_gym/Biped5Step-v2": {"horizon": 0.005},
    "pdqp_gym/Biped5StepResidual-v0": {"horizon": 0.1},
    "pdqp_gym/Biped5StepResidual-v0@batched": {"horizon": 0.1, "batch_rows": 1},
    "pdqp_gym/Biped5Walk-v0@model_error": {"horizon": 0.005, "model_error": {"link_mass": (0.9, 1.1)}},
    "pdqp_gym/ArmTrack-v0@model_error": {
        "horizon": 0.005,
        "payload_mass": (0.0, 2.0),
        "model_error": {"link_mass": (0.9, 1.1), "com_offset": (-0.005, 0.005), "latency": 1},
    },
    "pdqp_gym/ArmTrackResidual-v0": {"horizon": 0.1},
}
"""Env ids with kwargs; ``@batched`` runs the residual envs' law as one batched call even for N = 3;
``@model_error`` draws a ModelError per sub-env (the arm's reloads its body for the centres of mass)."""


def split(case):
    """``(env_id, vector kwargs, single-env kwargs)`` of a case."""
    env_id = case.split("@")[0]
    kwargs = dict(CASES[case])
    return env_id, kwargs, {k: v for k, v in kwargs.items() if k != "batch_rows"}


N = 3
RESIDUAL_TOL = 1e-9
"""The residual envs' batched PD-QP equals the scalar one to rounding (1e-12, tests/baselines/test_batch.py);
the physics carries those last bits, well below this over these runs. The base envs are equal bit for bit."""


def assert_same(got, want, tol):
    """Equal structures; numbers equal bit for bit (tol 0) or to ``tol`` (NaN equal to NaN)."""
    assert type(got) is type(want), (type(got), type(want))
    if isinstance(got, dict):
        assert got.keys() == want.keys(), got.keys() ^ want.keys()
        for key in got:
            assert_same(got[key], want[key], tol)
    elif isinstance(got, (tuple, list)) or (isinstance(got, np.ndarray) and got.dtype == object):
        assert len(got) == len(want)
        for g, w in zip(got, want):
            assert_same(g, w, tol)
    elif isinstance(got, np.ndarray) and got.dtype.kind == "f" and tol:
        assert got.dtype == want.dtype
        np.testing.assert_allclose(got, want, rtol=tol, atol=tol, equal_nan=True)
    else:
        np.testing.assert_equal(got, want)


def actions(env, rng, steps):
    high = env.single_action_space.high
    return [rng.uniform(-1, 1, env.action_space.shape) * 0.2 * high for _ in range(steps)]


def run(env, acts, seed):
    out = [env.reset(seed=seed)]
    out += [env.step(a) for a in acts]
    return out


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_equals_sync_vector_env(case, mode, rng):
    env_id, kwargs, single_kwargs = split(case)
    vec = gym.make_vec(
        env_id, num_envs=N, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs
    )
    sync = gym.make_vec(env_id, num_envs=N, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode},
                        **single_kwargs)  # fmt: skip
    try:
        assert isinstance(vec.unwrapped, PDQPVectorEnv)
        assert vec.metadata["autoreset_mode"] is mode
        assert vec.observation_space == sync.observation_space and vec.action_space == sync.action_space
        acts = actions(vec, rng, 12)
        ends = 0
        for got, want in zip(run(vec, acts, 7), run(sync, acts, 7)):
            assert_same(got, want, RESIDUAL_TOL if "Residual" in env_id else 0.0)
            if len(got) == 5:
                ends += int(got[2].sum() + got[3].sum())
                assert vec.observation_space.contains(got[0])
        assert ends >= N  # every sub-env went through an autoreset
    finally:
        vec.close()
        sync.close()


@pytest.mark.parametrize("case", sorted(CASES))
def test_vector_env_equals_n_single_envs_seeded_from_the_vector_seed(case, rng):
    env_id, kwargs, single_kwargs = split(case)
    vec = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)
    singles = [gym.make(env_id, **single_kwargs) for _ in range(N)]
    try:
        obs, info = vec.reset(seed=11)
        for i, env in enumerate(singles):
            o, inf = env.reset(seed=11 + i)
            np.testing.assert_array_equal(obs[i], o)
            assert info["mass_scale"][i] == inf["mass_scale"]
        done = np.zeros(N, dtype=bool)
        for a in actions(vec, rng, 8):
            obs, reward, terminated, truncated, info = vec.step(a)
            for i, env in enumerate(singles):
                if done[i]:  # NEXT_STEP: this step reset sub-env i
                    o, inf = env.reset()
                    r, term, trunc = 0.0, False, False
                else:
                    o, r, term, trunc, inf = env.step(a[i])
                tol = RESIDUAL_TOL if "Residual" in env_id else 0.0
                np.testing.assert_allclose(obs[i], o, rtol=tol, atol=tol)
                np.testing.assert_allclose(reward[i], r, rtol=tol, atol=tol)
                assert (terminated[i], truncated[i]) == (term, trunc)
                np.testing.assert_allclose(info["q"][i], inf["q"], rtol=tol, atol=tol)
            done = terminated | truncated
    finally:
        vec.close()
        for env in singles:
            env.close()


def test_mass_scale_ranges_are_drawn_per_sub_env():
    vec = gym.make_vec(
        "pdqp_gym/CartPoleTrackResidual-v0", num_envs=4, vectorization_mode="vector_entry_point"
    )
    try:
        _, info = vec.reset(seed=0)
        scales = info["mass_scale"]
        assert info["_mass_scale"].all()
        assert len(set(scales.tolist())) == 4 and ((scales >= 1.0) & (scales <= 3.0)).all()
    finally:
        vec.close()


def test_residual_vector_env_batches_one_law():
    vec = gym.make_vec(
        "pdqp_gym/CartPoleTrackResidual-v0", num_envs=4, vectorization_mode="vector_entry_point"
    )
    try:
        env = vec.unwrapped
        assert isinstance(env, ResidualPDQPVectorEnv)
        env.reset(seed=0)
        ctrl = env.law.controller
        ctrl.reset()
        env.step(np.zeros((4, 2)))
        assert ctrl.calls == 4 * env.substeps  # every robot's physics steps, through the one controller
    finally:
        vec.close()


def test_same_step_autoreset_reports_the_final_observation():
    vec = gym.make_vec("pdqp_gym/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       autoreset_mode="same_step", horizon=0.002)  # fmt: skip
    try:
        first, _ = vec.reset(seed=0)
        obs, _, _, truncated, info = vec.step(np.zeros((2, 2)))
        obs, _, _, truncated, info = vec.step(np.zeros((2, 2)))
        assert truncated.all() and info["_final_obs"].all()
        assert info["final_info"]["termination_reason"][0] == "time_limit"
        assert not np.array_equal(obs[0], info["final_obs"][0])  # obs is the new episode's
    finally:
        vec.close()


def test_disabled_autoreset_needs_a_masked_reset():
    vec = gym.make_vec("pdqp_gym/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       autoreset_mode=AutoresetMode.DISABLED, horizon=0.001)  # fmt: skip
    try:
        vec.reset(seed=0)
        _, _, _, truncated, _ = vec.step(np.zeros((2, 2)))
        assert truncated.all()
        with pytest.raises(gym.error.ResetNeeded, match="reset_mask"):
            vec.step(np.zeros((2, 2)))
        obs, info = vec.reset(options={"reset_mask": np.array([True, False])})
        assert info["_t"].tolist() == [True, False]
        with pytest.raises(gym.error.ResetNeeded):
            vec.step(np.zeros((2, 2)))
        vec.reset(options={"reset_mask": np.array([False, True])})
        vec.step(np.zeros((2, 2)))
    finally:
        vec.close()


def test_bad_input_is_a_clear_error():
    vec = gym.make_vec("pdqp_gym/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point")
    try:
        with pytest.raises(gym.error.ResetNeeded):
            vec.step(np.zeros((2, 2)))
        vec.reset(seed=0)
        with pytest.raises(ValueError, match=r"actions must have shape \(2, 2\), got \(3, 2\)"):
            vec.step(np.zeros((3, 2)))
        obs, *_ = vec.step(np.zeros((2, 2)))
        with pytest.raises(ValueError, match=r"finite; rows \[1\] are not"):
            vec.step(np.array([[1.0, 0.0], [np.nan, 0.0]]))
        q = [env.unwrapped._q for env in vec.unwrapped.envs]
        assert [env.unwrapped._steps for env in vec.unwrapped.envs] == [1, 1]  # no sub-env moved
        np.testing.assert_array_equal(q, obs[:, :2])
        with pytest.raises(ValueError, match="real numbers, got dtype complex128"):
            vec.step(np.zeros((2, 2)) + 1j)
        with pytest.raises(ValueError, match="num_envs=2"):
            vec.reset(seed=[1, 2, 3])
    finally:
        vec.close()
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        gym.make_vec("pdqp_gym/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     autoreset_mode="sometimes")  # fmt: skip
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        gym.make_vec("pdqp_gym/CartPole-v0", num_envs=0, vectorization_mode="vector_entry_point")


def test_gymnasium_vector_wrappers_run_on_it():
    vec = gym.make_vec(
        "pdqp_gym/CartPole-v0", num_envs=2, vectorization_mode="vector_entry_point", horizon=0.005
    )
    env = gym.wrappers.vector.RecordEpisodeStatistics(vec)
    try:
        env.reset(seed=0)
        for _ in range(6):
            _, _, _, _, info = env.step(np.zeros((2, 2)))
            if "episode" in info:
                break
        assert info["_episode"].all() and (info["episode"]["l"] == 5).all()
    finally:
        env.close()


@pytest.mark.parametrize(("compiled", "batch_rows"), [(True, 24), (False, 24), (False, 1)])
def test_residual_vector_env_law_paths_equal_single_envs(compiled, batch_rows, monkeypatch):
    """The residual vector env's three laws (compiled, row by row in Python, one numpy batch) step as N single
    envs do, through autoresets that leave the robots at different steps, and leave each base env as its own
    step() would: a pickled copy continues identically."""
    import pickle

    from pdqp_gym.qp import clf_box_jit

    # The test install (the dev extra) has Numba: the compiled law is always tested, never skipped.
    assert clf_box_jit.AVAILABLE or not compiled, "Numba is missing: install the dev (or fast) extra"
    monkeypatch.setattr(clf_box_jit, "AVAILABLE", compiled)
    env_id, n = "pdqp_gym/CartPoleTrackResidual-v0", 4
    kwargs = {"horizon": 0.3, "theta_limit": 0.1}  # the pole passes 0.1 rad within a few agent steps
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", batch_rows=batch_rows,
                       **kwargs)  # fmt: skip
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    rng = np.random.default_rng(5)
    try:
        obs, _ = vec.reset(seed=3)
        for i, env in enumerate(singles):
            np.testing.assert_array_equal(obs[i], env.reset(seed=3 + i)[0])
        done = np.zeros(n, dtype=bool)
        ends = set()
        for _ in range(14):
            a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
            obs, reward, terminated, truncated, info = vec.step(a)
            for i, env in enumerate(singles):
                if done[i]:
                    o, inf = env.reset()
                    r, term, trunc = 0.0, False, False
                else:
                    o, r, term, trunc, inf = env.step(a[i])
                np.testing.assert_allclose(obs[i], o, rtol=0, atol=RESIDUAL_TOL)
                np.testing.assert_allclose(reward[i], r, rtol=0, atol=RESIDUAL_TOL)
                assert (terminated[i], truncated[i]) == (term, trunc)
                if done[i]:
                    continue
                for key in ("sq_error_sum", "delta_max", "cost", "t"):
                    np.testing.assert_allclose(info[key][i], inf[key], rtol=0, atol=RESIDUAL_TOL)
                for key in ("substeps", "limit_hit_steps", "clf_active_steps", "termination_reason"):
                    assert info[key][i] == inf[key], key
                if term or trunc:
                    ends.add((inf["termination_reason"], inf["substeps"]))
            done = terminated | truncated
        # Episodes ended within an agent step and at its end, so the robots' clocks parted.
        assert any(k < vec.unwrapped.substeps for _, k in ends) and len(ends) > 1, ends
        base = vec.unwrapped.envs[0].env
        copy = pickle.loads(pickle.dumps(base))
        try:
            u = np.array([10.0, -5.0])
            np.testing.assert_array_equal(copy.step(u)[0], base.step(u)[0])
        finally:
            copy.close()
    finally:
        vec.close()
        for env in singles:
            env.close()
