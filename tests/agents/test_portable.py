"""The portable agent format: numpy's forward pass equals SB3's, files are validated, no pickle, no torch."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import pdqp_gym  # noqa: F401
import pdqp_gym.agents
from pdqp_gym.agents import make_controller, portable
from pdqp_gym.agents.export import ExportError, export_file, policy_spec
from pdqp_gym.agents.registry import shipped_path, trained_on

NAMES = ("residual_ppo", "residual_ppo_torque", "residual_ppo_raw")
SHIPPED = [(robot, name) for robot in ("cartpole", "biped5") for name in NAMES]
EVERY_SHIPPED = sorted(
    (path.parent.name, path.name.removesuffix(".policy.json"))
    for path in (Path(pdqp_gym.agents.__file__).parent / "data").glob("*/*.policy.json")
)
"""Every agent the package ships (``agents/data/<robot>/<name>.policy.json``)."""


def test_every_shipped_agent_is_found():
    assert len(EVERY_SHIPPED) >= 10 and set(SHIPPED) <= set(EVERY_SHIPPED)
    assert {robot for robot, _ in EVERY_SHIPPED} == set(ENVS)


ENVS = {"cartpole": "pdqp_gym/CartPoleTrack-v0", "biped5": "pdqp_gym/Biped5Step-v1",
        "panda": "pdqp_gym/ArmTrack-v0"}  # fmt: skip
ATOL = 1e-6
"""|numpy − SB3| allowed per action entry. Both round the network's output to float32 (SB3 computes in
float32 throughout, the numpy path in float64); 1e-6 is ~8 float32 ulps at |a| ≈ 1."""


class Recorder:
    """A policy wrapper that records every observation and action of a closed loop."""

    def __init__(self, policy) -> None:
        self.policy, self.obs, self.actions = policy, [], []

    def predict(self, obs, deterministic=True):
        action, state = self.policy.predict(obs, deterministic=deterministic)
        self.obs.append(np.array(obs))
        self.actions.append(np.array(action))
        return action, state


def episode(robot: str, name: str, mass_scale: float, seeds=(0,), sb3: bool = False, policy=None):
    """Evaluation-harness episodes of a shipped agent, one env for all seeds: its numpy path, SB3's
    (``sb3``), or ``policy`` in its place.

    Returns ``(recorder, qs, rmse)`` of the last seed; the recorder holds every seed's queries.
    """
    from stable_baselines3 import PPO

    env = gym.make(trained_on(name, robot) or ENVS[robot], mass_scale=mass_scale)  # its own base env
    ctrl = make_controller(name, env)
    assert ctrl.info["format"] == "portable"
    if sb3:
        policy = PPO.load(shipped_path(name, robot), device="cpu")
    ctrl.policy = rec = Recorder(ctrl.policy if policy is None else policy)
    for seed in seeds:
        _, info = env.reset(seed=seed)
        ctrl.reset()
        qs, sq = [], 0.0
        while True:
            u = ctrl(info["t"], info["q"], info["qd"])
            _, _, terminated, truncated, info = env.step(u)
            qs.append(info["q"].copy())
            sq += float(info["error"] @ info["error"])
            if terminated or truncated:
                break
    env.close()
    return rec, np.array(qs), np.sqrt(sq / len(qs))


@pytest.fixture(scope="module")
def sb3_models():
    from stable_baselines3 import PPO

    return {(r, n): PPO.load(shipped_path(n, r), device="cpu") for r, n in EVERY_SHIPPED}


# ---------------------------------------------------------------------------- equivalence with SB3
def float64_reference(robot: str, name: str, obs: np.ndarray) -> np.ndarray:
    """The shipped PPO policy's deterministic action in float64 throughout, from the raw arrays:
    clip(W3 tanh(W2 tanh(W1 x + b1) + b2) + b3, -1, 1)."""
    _, npz = portable.paths(shipped_path(name, robot))
    with np.load(npz, allow_pickle=False) as w:
        h = obs.astype(np.float64)
        for i in range(3):
            h = h @ w[f"pi.{i}.weight"].astype(np.float64).T + w[f"pi.{i}.bias"]
            h = np.tanh(h) if i < 2 else h
    return np.clip(h, -1.0, 1.0)


@pytest.mark.expensive
@pytest.mark.parametrize("robot,name", EVERY_SHIPPED)
def test_numpy_forward_pass_equals_sb3_predict_on_10000_observations(robot, name, sb3_models):
    """In-distribution observations (every policy query of real episodes at mass 1, 2, 3), then wide
    random ones: uniform over the whole observation box, every entry anywhere in ±10 at once (the
    observation is clipped to ±10, so no env input is wider)."""
    model = sb3_models[(robot, name)]
    _, policy = portable.read(shipped_path(name, robot))
    # a cart-pole episode has 500 queries, a biped step 8-21, a 20-step walk about 430, an arm episode 500
    # or fewer (a limit ends it)
    walk = trained_on(name, robot) == "pdqp_gym/Biped5Walk-v0"
    seeds = range(1) if walk else {"cartpole": range(2), "biped5": range(20)}.get(robot, range(10))
    real = [o for m in (1.0, 2.0, 3.0) for o in episode(robot, name, m, seeds)[0].obs]
    n = policy.obs_dim
    rng = np.random.default_rng(0)
    wide = rng.uniform(-10.0, 10.0, (10_000 - len(real), n))
    obs = np.concatenate([np.array(real), wide]).astype(np.float32)
    assert obs.shape == (10_000, n) and len(real) >= 600
    expected, _ = model.predict(obs, deterministic=True)
    got, _ = policy.predict(obs)
    assert got.dtype == np.float32 and got.shape == expected.shape
    np.testing.assert_allclose(got, expected, rtol=0, atol=ATOL)
    for o in obs[:: 10_000 // 200]:  # batch 1, the path the controller uses
        np.testing.assert_allclose(
            policy.predict(o)[0], model.predict(o, deterministic=True)[0], rtol=0, atol=ATOL
        )


@pytest.mark.parametrize("robot,name", EVERY_SHIPPED)
def test_numpy_forward_pass_is_the_float64_network_rounded_once(robot, name, sb3_models):
    """Beyond the box too (normal, σ = 10): numpy is within half a float32 ulp (3e-8 at |a| < 1) of the
    network evaluated in float64, while SB3's float32 arithmetic errs by up to ~1.5e-6 there."""
    _, policy = portable.read(shipped_path(name, robot))
    obs = np.random.default_rng(1).normal(0.0, 10.0, (5000, policy.obs_dim)).astype(np.float32)
    exact = float64_reference(robot, name, obs)
    np.testing.assert_allclose(policy.predict(obs)[0], exact, rtol=0, atol=3.0e-8)
    sb3, _ = sb3_models[(robot, name)].predict(obs, deterministic=True)
    np.testing.assert_allclose(sb3, exact, rtol=0, atol=1e-5)


@pytest.mark.expensive
@pytest.mark.parametrize("robot,name", SHIPPED)
def test_closed_loop_episode_numpy_path_equals_sb3_path(robot, name, sb3_models):
    """One episode (mass scale 2, seed 0) through both paths.

    - At every query of the numpy path's episode, SB3's predict on the same observation agrees to ATOL.
    - Both episodes make the same number of queries and end the same way.
    - Their actions agree to ATOL and their configurations to 1e-6 over the whole episode, except where
      the closed loop itself amplifies float32 noise: the biped's reference-mode agent chatters near the
      end of its step (δ alternates every physics step) and grows a 1e-7 difference to ~1e-2; there the
      two agree over the first 0.3 s and their RMSEs within 1 % (the next test shows SB3 against itself
      diverging the same way).

    Not to 1e-9: SB3's own float32 output moves by ~1e-7 with the batch size
    (benchmarks/agent_inference.py), so two correct implementations differ by that much at each query.
    """
    ours, q_ours, rmse_ours = episode(robot, name, 2.0)
    theirs, q_theirs, rmse_theirs = episode(robot, name, 2.0, sb3=True)
    model = sb3_models[(robot, name)]
    for obs, action in zip(ours.obs, ours.actions):
        np.testing.assert_allclose(action, model.predict(obs, deterministic=True)[0], rtol=0, atol=ATOL)
    assert len(ours.actions) == len(theirs.actions) and len(q_ours) == len(q_theirs)
    a, b = np.array(ours.actions), np.array(theirs.actions)
    head = len(a)
    if (robot, name) == ("biped5", "residual_ppo"):
        head = int(0.3 / 0.02)  # agent periods in the first 0.3 s
        assert rmse_ours == pytest.approx(rmse_theirs, rel=0.01)
    else:
        assert rmse_ours == pytest.approx(rmse_theirs, rel=1e-6)
    np.testing.assert_allclose(a[:head], b[:head], rtol=0, atol=ATOL)
    np.testing.assert_allclose(q_ours[: 20 * head], q_theirs[: 20 * head], rtol=0, atol=1e-6)


@pytest.mark.expensive
def test_the_chattering_loop_amplifies_sb3_s_own_float32_noise(sb3_models):
    """The exception above is the loop's: SB3 against SB3 with every observation moved by one float32 ulp
    diverges past ATOL too, by more than 1e-4 in an action."""

    class Nudged:
        def __init__(self, model) -> None:
            self.model = model

        def predict(self, obs, deterministic=True):
            return self.model.predict(np.nextafter(obs, np.float32(np.inf)), deterministic=deterministic)

    model = sb3_models[("biped5", "residual_ppo")]
    base, _, _ = episode("biped5", "residual_ppo", 2.0, policy=model)
    nudged, _, _ = episode("biped5", "residual_ppo", 2.0, policy=Nudged(model))
    k = min(len(base.actions), len(nudged.actions))
    assert np.max(np.abs(np.array(base.actions[:k]) - np.array(nudged.actions[:k]))) > 1e-4


def test_shipped_exports_are_up_to_date_and_reproducible(tmp_path):
    """Each shipped .zip has its export; re-exporting it gives the same weights file, byte for byte."""
    for robot, name in SHIPPED:
        src = shipped_path(name, robot)
        json_path, npz_path = portable.paths(src)
        doc, _ = portable.read(json_path)
        assert doc["source"]["sha256"] == portable.sha256(src), f"{json_path} is stale: re-export it"
        copy = tmp_path / robot / src.name
        copy.parent.mkdir(exist_ok=True)
        shutil.copyfile(src, copy)
        new_json, new_npz = export_file(copy)
        assert new_npz.read_bytes() == npz_path.read_bytes()
        new = json.loads(new_json.read_text())
        assert new["policy"] == doc["policy"] and new["agent"] == doc["agent"]


# ---------------------------------------------------------------------------- the three algorithms
class _Box(gym.Env):
    """A do-nothing env with an asymmetric action box (so unscaling is not the identity)."""

    observation_space = spaces.Box(-5.0, 5.0, (4,), np.float32)
    action_space = spaces.Box(np.array([-2.0, 0.0], np.float32), np.array([2.0, 5.0], np.float32))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.zeros(4, np.float32), {}

    def step(self, action):
        return np.zeros(4, np.float32), 0.0, False, False, {}


def _model(kind: str):
    import torch
    from stable_baselines3 import PPO, SAC, TD3

    env = _Box()
    small = {"net_arch": [16, 16]}
    return {
        "ppo": lambda: PPO("MlpPolicy", env, policy_kwargs=small, seed=1, device="cpu"),
        "ppo_relu": lambda: PPO(
            "MlpPolicy", env, policy_kwargs={**small, "activation_fn": torch.nn.ReLU}, seed=1, device="cpu"
        ),  # fmt: skip
        "ppo_gsde_squashed": lambda: PPO(
            "MlpPolicy",
            env,
            use_sde=True,
            seed=1,
            device="cpu",
            policy_kwargs={**small, "squash_output": True},
        ),  # fmt: skip
        "sac": lambda: SAC("MlpPolicy", env, policy_kwargs=small, seed=1, device="cpu"),
        "sac_gsde": lambda: SAC("MlpPolicy", env, use_sde=True, policy_kwargs=small, seed=1, device="cpu"),
        "td3": lambda: TD3("MlpPolicy", env, policy_kwargs=small, seed=1, device="cpu"),
        "td3_elu": lambda: TD3(
            "MlpPolicy", env, policy_kwargs={**small, "activation_fn": torch.nn.ELU}, seed=1, device="cpu"
        ),  # fmt: skip
    }[kind]()


def _perturb(model) -> None:
    """Random weights of a realistic size (a fresh SB3 head is initialised near zero)."""
    import torch

    gen = torch.Generator().manual_seed(3)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.copy_(torch.randn(p.shape, generator=gen) * 0.3)


@pytest.mark.parametrize(
    "kind", ["ppo", "ppo_relu", "ppo_gsde_squashed", "sac", "sac_gsde", "td3", "td3_elu"]
)
def test_ppo_sac_td3_forward_passes(kind, tmp_path):
    model = _model(kind)
    _perturb(model)
    spec, arrays = policy_spec(model)
    json_path, _ = portable.write(tmp_path / "m.zip", spec, arrays, agent={}, source={})
    _, policy = portable.read(json_path)
    rng = np.random.default_rng(1)
    obs = np.concatenate([rng.uniform(-5, 5, (1000, 4)), rng.normal(0, 5, (1000, 4))]).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    got, _ = policy.predict(obs)
    # 1e-5, the export's self-check: SB3's float32 error grows with the pre-activations, and these
    # random weights (to make every output move) are larger than trained ones
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5)
    assert np.ptp(expected[:, 1]) > 1.0  # the outputs cover the box, not one corner
    want = {"ppo": ("none", "clip"), "ppo_relu": ("none", "clip"), "ppo_gsde_squashed": ("tanh", "unscale"),
            "sac": ("tanh", "unscale"), "sac_gsde": ("tanh", "unscale"), "td3": ("none", "unscale"),
            "td3_elu": ("none", "unscale")}[kind]  # fmt: skip
    assert (spec["squash"], spec["action"]["postprocess"]) == want


def test_the_self_check_allows_float32_rounding_and_refuses_a_wrong_weight():
    """Large weights (×10 of _perturb's) make SB3's float32 pass differ from the exact one by more than
    1e-5 on wide observations, as a trained SAC actor's did (3.0e-5 at 40 000 steps): the self-check
    passes it, since the difference is float32 rounding (float32_spread); a weight off by 1e-3 fails."""
    import torch

    from pdqp_gym.agents.export import SELF_CHECK_ATOL, float32_spread, self_check

    model = _model("sac")
    gen = torch.Generator().manual_seed(5)
    with torch.no_grad():
        for p in model.policy.actor.parameters():
            p.copy_(torch.randn(p.shape, generator=gen) * 3.0)
    spec, arrays = policy_spec(model)
    policy = portable.PortablePolicy(spec, arrays)
    err = self_check(model, policy)
    assert SELF_CHECK_ATOL < err < 1e-3  # beyond the old fixed 1e-5, and still rounding-sized
    obs = np.random.default_rng(0).uniform(-1, 1, (200, 4)).astype(np.float32)
    assert float32_spread(policy, obs).max() > 1e-6
    key = spec["layers"][0]["weight"]
    bumped = np.array(arrays[key], copy=True)
    bumped.flat[0] += 1e-3
    wrong = {**arrays, key: bumped}
    with pytest.raises(ExportError, match="differs from SB3's predict by .* float32 rounding"):
        self_check(model, portable.PortablePolicy(spec, wrong))


def test_vecnormalize_statistics_are_part_of_the_policy(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    model = _model("ppo")
    _perturb(model)
    venv = VecNormalize(DummyVecEnv([_Box]), clip_obs=3.0)
    rng = np.random.default_rng(2)
    venv.obs_rms.mean = rng.normal(0, 2, 4)
    venv.obs_rms.var = rng.uniform(0.1, 4, 4)
    spec, arrays = policy_spec(model, venv)
    json_path, _ = portable.write(tmp_path / "m.zip", spec, arrays, agent={}, source={})
    _, policy = portable.read(json_path)
    obs = rng.normal(0, 5, (2000, 4)).astype(np.float32)
    expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    np.testing.assert_allclose(policy.predict(obs)[0], expected, rtol=0, atol=1e-5)
    assert np.ptp(expected[:, 1]) > 1.0


def test_what_cannot_be_exported_is_refused():
    import torch

    from pdqp_gym.agents.export import _layers

    with pytest.raises(ExportError, match="cannot export layer LayerNorm"):
        _layers([torch.nn.Linear(4, 4), torch.nn.LayerNorm(4)], {})


# ---------------------------------------------------------------------------- validation
@pytest.fixture()
def copy(tmp_path):
    """A copy of the shipped cart-pole export, and a writer that rewrites it (weights hash kept valid)."""
    json_path, npz_path = portable.paths(shipped_path("residual_ppo", "cartpole"))
    dst = tmp_path / json_path.name
    shutil.copyfile(json_path, dst)
    shutil.copyfile(npz_path, tmp_path / npz_path.name)
    doc = json.loads(dst.read_text())
    with np.load(npz_path, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}

    def rewrite(doc=doc, arrays=arrays):
        target = tmp_path / npz_path.name
        with target.open("wb") as f:
            np.savez(f, **arrays)
        doc = json.loads(json.dumps(doc))
        doc["weights"]["sha256"] = portable.sha256(target)
        dst.write_text(json.dumps(doc))
        return dst

    return dst, doc, arrays, rewrite


def test_the_shipped_export_reads_back(copy):
    dst, *_ = copy
    doc, policy = portable.read(dst)
    assert repr(policy) == "PortablePolicy(ppo, 25 -> 64 -> 64 -> 2)"
    with pytest.raises(ValueError, match="deterministic policy only"):
        policy.predict(np.zeros(25), deterministic=False)
    with pytest.raises(ValueError, match=r"takes \(25,\) or \(batch, 25\)"):
        policy.predict(np.zeros(24))


def test_an_object_array_is_refused_without_unpickling_it(copy, tmp_path, payload):
    """A pickled payload inside the .npz, with a matching hash: np.load(allow_pickle=False) refuses it."""
    dst, doc, arrays, rewrite = copy
    marker = tmp_path / "payload-ran.txt"
    npz = dst.with_name(doc["weights"]["file"])
    with npz.open("wb") as f:
        np.savez(f, **arrays, evil=np.array([payload(marker)], dtype=object))
    doc["weights"]["sha256"] = portable.sha256(npz)
    dst.write_text(json.dumps(doc))
    with pytest.raises(portable.PortableFormatError, match="not a plain .npz"):
        portable.read(dst)
    assert not marker.exists()


def _edit(doc, path, value):
    doc = json.loads(json.dumps(doc))
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return doc


@pytest.mark.parametrize(
    "path,value,match",
    [
        (("format",), "pdqp_gym.portable_policy/0", "expected 'pdqp_gym.portable_policy/1'"),
        (("policy", "layers", 0, "in"), 24, "takes 24 inputs, the layer before gives 25"),
        (("policy", "layers", 0, "in"), True, r"layers\[0\].in must be int"),
        (("policy", "layers", 0, "weight"), "nope", "names array 'nope'"),
        (("policy", "layers", 2, "out"), 3, r"has shape \(64, 64\), expected \(3, 64\)"),
        (("policy", "layers", 1, "name"), "gelu", "'gelu' is not one of"),
        (("policy", "layers", 1, "type"), "conv", "must be 'linear' or 'activation'"),
        (("policy", "observation", "shape"), [25, 1], r"must be \[n\]"),
        (("policy", "action", "low"), [-1.0], "must be 2 finite numbers"),
        (("policy", "action", "high"), [-1.0, 1.0], "needs low < high"),
        (("policy", "action", "postprocess"), "none", "must be one of"),
        (("policy", "squash"), "sigmoid", "must be one of"),
        (("weights", "file"), "../elsewhere.policy.npz", "must be a file name"),
        (("policy", "layers"), "linear", "policy.layers must be list"),
    ],
)
def test_malformed_documents_are_refused_with_the_reason(copy, path, value, match):
    dst, doc, arrays, rewrite = copy
    rewrite(doc=_edit(doc, path, value))
    with pytest.raises(portable.PortableFormatError, match=match):
        portable.read(dst)


def test_weights_that_do_not_match_are_refused(copy):
    dst, doc, arrays, rewrite = copy
    npz = dst.with_name(doc["weights"]["file"])
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 0xFF
    npz.write_bytes(bytes(data))
    with pytest.raises(portable.PortableFormatError, match="does not match the SHA-256"):
        portable.read(dst)
    rewrite(arrays={**arrays, "extra": np.zeros(3, np.float32)})
    with pytest.raises(
        portable.PortableFormatError, match=r"does not use the weights file's arrays \['extra'\]"
    ):
        portable.read(dst)
    rewrite(arrays={**arrays, "pi.0.bias": np.full(64, np.nan, np.float32)})
    with pytest.raises(portable.PortableFormatError, match="non-finite"):
        portable.read(dst)
    rewrite(arrays={**arrays, "pi.0.bias": np.zeros(64, np.int64)})
    with pytest.raises(portable.PortableFormatError, match="dtype int64"):
        portable.read(dst)
    dst.write_text("{not json")
    with pytest.raises(portable.PortableFormatError, match="not valid JSON"):
        portable.read(dst)


# ---------------------------------------------------------------------------- no torch
def test_evaluating_the_shipped_agents_imports_neither_torch_nor_sb3(tmp_path):
    """`import pdqp_gym.agents` and a pdqp-eval sweep of every shipped agent on both robots, in a fresh
    interpreter; then neither module is in sys.modules."""
    code = textwrap.dedent(f"""
        import csv, sys
        import pdqp_gym.agents
        assert "torch" not in sys.modules and "stable_baselines3" not in sys.modules, "import"
        from pdqp_gym.evaluation.cli import main
        code = main(["--controllers", "residual_ppo,residual_ppo_torque,residual_ppo_raw",
                     "--envs", "CartPoleTrack-v0,Biped5Step-v1", "--mass-scales", "2", "--seeds", "0",
                     "--horizon", "0.5", "--workers", "1", "--out", {str(tmp_path / "eval")!r},
                     "--no-progress", "--no-report"])
        rows = list(csv.DictReader(open({str(tmp_path / "eval" / "results.csv")!r})))
        print(code, len(rows), sorted({{r["status"] for r in rows}}),
              [m for m in ("torch", "stable_baselines3") if m in sys.modules])
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[-2] == "0 6 ['ok'] []", out.stdout
