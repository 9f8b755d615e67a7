"""Sweep specs: lists and ranges, names checked against the registries, episode ids, sweep files, presets."""

from __future__ import annotations

import pytest

from pdqp_gym import baselines
from pdqp_gym.agents.registry import listed_on, trained_on
from pdqp_gym.envs import ENV_IDS
from pdqp_gym.evaluation import SpecError, Sweep, preset
from pdqp_gym.evaluation.spec import (
    Episode,
    env_class,
    latest_env_ids,
    parse_mass_scales,
    parse_seeds,
    read_sweep_file,
    resolve_env,
    robot_of,
)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("0-4", [0, 1, 2, 3, 4]),
        ("0,3,7", [0, 3, 7]),
        ("0-2,10", [0, 1, 2, 10]),
        ([5, "1-2"], [5, 1, 2]),
        ("3,3,1-3", [3, 1, 2]),
        (7, [7]),
    ],
)
def test_seeds(text, expected):
    assert parse_seeds(text) == expected


@pytest.mark.parametrize(
    "text, expected",
    [
        ("1,2,3", [1.0, 2.0, 3.0]),
        ("1:3:0.5", [1.0, 1.5, 2.0, 2.5, 3.0]),
        ("1:3:1,5", [1.0, 2.0, 3.0, 5.0]),
        ([1, 2.5], [1.0, 2.5]),
        ("0.1:0.3:0.1", [0.1, 0.2, 0.3]),
    ],
)
def test_mass_scales(text, expected):
    assert parse_mass_scales(text) == expected


@pytest.mark.parametrize("bad", ["4-1", "a", "-1", "1.5", ""])
def test_bad_seeds(bad):
    with pytest.raises(SpecError):
        parse_seeds(bad)


@pytest.mark.parametrize("bad", ["0", "-1", "nan", "3:1:1", "1:3:0", "x", "inf"])
def test_bad_mass_scales(bad):
    with pytest.raises(SpecError):
        parse_mass_scales(bad)


def test_unknown_names_give_one_line_with_the_valid_ones():
    with pytest.raises(SpecError) as exc:
        Sweep(controllers=["nope"]).plan()
    msg = str(exc.value)
    assert "\n" not in msg and "unknown controller 'nope'" in msg
    assert all(name in msg for name in baselines.available()) and "residual" in msg
    with pytest.raises(SpecError) as exc:
        Sweep(envs=["Nope-v0"]).plan()
    assert "\n" not in str(exc.value) and all(env_id in str(exc.value) for env_id in ENV_IDS)
    with pytest.raises(SpecError) as exc:
        preset("slow")
    assert str(exc.value) == "unknown preset 'slow'; valid: paper, quick, robustness"


def test_env_names_and_latest_versions():
    assert resolve_env("CartPole-v0") == "pdqp_gym/CartPole-v0" == resolve_env("pdqp_gym/CartPole-v0")
    latest = latest_env_ids()
    tasks = {env_id.split("/")[1].rsplit("-v", 1)[0] for env_id in ENV_IDS}
    assert len(latest) == len(tasks)  # one version per task: the newest
    for env_id in ENV_IDS:
        name, version = env_id.rsplit("-v", 1)
        assert any(
            other.rsplit("-v", 1)[0] == name and int(other.rsplit("-v", 1)[1]) >= int(version)
            for other in latest
        )
    assert {robot_of(e) for e in latest} == {"cartpole", "biped5", "panda"}


def test_plan_takes_the_controllers_from_the_registry():
    episodes, notes = Sweep(mass_scales=[1], seeds=[0]).plan()
    for env_id in latest_env_ids():
        ran = sorted(e.controller for e in episodes if e.env == env_id)
        # the registry's controllers, then the shipped agents (registered into the same registry)
        robot = robot_of(env_id)
        agents = [a for a in baselines.available(robot, kind="agent") if listed_on(a, robot, env_id)]
        assert ran == sorted(baselines.available(robot) + agents)
        if not env_class(env_id).lists_shipped_agents:  # the honest bipeds: only agents trained on them
            assert all(trained_on(a, robot) == env_id for a in agents)
    named = Sweep(
        controllers=["pd"], envs=["CartPole-v0", "CartPoleTrack-v0"], mass_scales="1,3", seeds="0-2"
    )
    episodes = named.episodes()
    assert len(episodes) == 2 * 2 * 3
    assert [(e.env, e.mass_scale, e.seed) for e in episodes][:4] == [
        ("pdqp_gym/CartPole-v0", 1.0, 0),
        ("pdqp_gym/CartPole-v0", 1.0, 1),
        ("pdqp_gym/CartPole-v0", 1.0, 2),
        ("pdqp_gym/CartPole-v0", 3.0, 0),
    ]


def test_a_controller_for_no_selected_robot_is_an_error(monkeypatch):
    from pdqp_gym.baselines import registry

    monkeypatch.setitem(registry._ENTRIES, "cartpole_only", {})
    baselines.register("cartpole_only", "cartpole", "pdqp_gym.baselines.pd:PD", {"Kp": 1.0, "Kd": 1.0})
    with pytest.raises(SpecError, match="'cartpole_only' is not available for any selected env") as exc:
        Sweep(controllers=["cartpole_only"], envs=["Biped5Step-v0"]).plan()
    assert "\n" not in str(exc.value)
    episodes, notes = Sweep(
        controllers=["cartpole_only"], envs=["Biped5Step-v0", "CartPole-v0"], seeds=[0]
    ).plan()
    assert {e.env for e in episodes} == {"pdqp_gym/CartPole-v0"}
    assert notes == ["cartpole_only skipped on Biped5Step-v0: not implemented for biped5"]


def test_gain_sets_add_episodes_only_for_the_controllers_they_name():
    sweep = Sweep(
        controllers=["pd", "mf_pdqp"],
        envs=["CartPole-v0"],
        mass_scales=[1],
        seeds=[0, 1],
        gains={"stiff": {"mf_pdqp": {"Kp": 400.0}}},
    )
    episodes = sweep.episodes()
    assert sorted(e.entry for e in episodes) == [
        "mf_pdqp",
        "mf_pdqp",
        "mf_pdqp[stiff]",
        "mf_pdqp[stiff]",
        "pd",
        "pd",
    ]
    assert [e.overrides for e in episodes if e.gains == "stiff"] == [{"Kp": 400.0}] * 2


def test_episode_id_is_stable_and_covers_every_field():
    ep = Episode("pd", "pdqp_gym/CartPole-v0", 2.0, 3, env_kwargs={"horizon": 1.0})
    assert ep.episode_id == Episode.from_dict(ep.to_dict()).episode_id
    assert len(ep.episode_id) == 16
    others = [
        Episode("mf_pdqp", ep.env, 2.0, 3, env_kwargs={"horizon": 1.0}),
        Episode("pd", "pdqp_gym/CartPoleTrack-v0", 2.0, 3, env_kwargs={"horizon": 1.0}),
        Episode("pd", ep.env, 2.5, 3, env_kwargs={"horizon": 1.0}),
        Episode("pd", ep.env, 2.0, 4, env_kwargs={"horizon": 1.0}),
        Episode("pd", ep.env, 2.0, 3, env_kwargs={"horizon": 2.0}),
        Episode("pd", ep.env, 2.0, 3, "hi", {"Kp": 1.0}, env_kwargs={"horizon": 1.0}),
    ]
    assert len({o.episode_id for o in others} | {ep.episode_id}) == len(others) + 1


def test_env_kwargs_star_and_per_env():
    sweep = Sweep(
        envs=["CartPole-v0", "CartPoleTrack-v0"],
        controllers=["pd"],
        mass_scales=[1],
        seeds=[0],
        env_kwargs={"*": {"horizon": 1.0}, "CartPoleTrack-v0": {"horizon": 2.0, "x_limit": 5.0}},
    )
    by_env = {e.env: e.env_kwargs for e in sweep.episodes()}
    assert by_env == {
        "pdqp_gym/CartPole-v0": {"horizon": 1.0},
        "pdqp_gym/CartPoleTrack-v0": {"horizon": 2.0, "x_limit": 5.0},
    }
    with pytest.raises(SpecError, match="mass_scales"):
        Sweep(env_kwargs={"*": {"mass_scale": 2.0}}).plan()


@pytest.mark.parametrize("suffix", ["toml", "yaml"])
def test_sweep_files(tmp_path, suffix):
    text = {
        "toml": 'preset = "quick"\nname = "mine"\ncontrollers = ["pd"]\nenvs = "CartPole-v0"\n'
        'mass_scales = "1:2:0.5"\n'
        'seeds = "0-1"\nout = "x"\n[env_kwargs."*"]\nhorizon = 0.5\n[gains.soft.pd]\nKp = 50.0\n',
        "yaml": 'preset: quick\nname: mine\ncontrollers: [pd]\nenvs: CartPole-v0\nmass_scales: "1:2:0.5"\n'
        'seeds: 0-1\nout: x\nenv_kwargs: {"*": {horizon: 0.5}}\ngains: {soft: {pd: {Kp: 50.0}}}\n',
    }[suffix]
    path = tmp_path / f"sweep.{suffix}"
    path.write_text(text)
    data = read_sweep_file(path)
    sweep = Sweep.from_dict({k: v for k, v in data.items() if k not in ("out", "preset")})
    assert sweep.name == "mine" and sweep.controllers == ["pd"] and sweep.seeds == [0, 1]
    assert sweep.mass_scales == [1.0, 1.5, 2.0]
    episodes = sweep.episodes()
    assert len(episodes) == 2 * 3 * 2 and {e.env_kwargs["horizon"] for e in episodes} == {0.5}
    with pytest.raises(SpecError, match="unknown sweep key 'bogus'"):
        Sweep.from_dict({"bogus": 1})


def test_presets():
    quick = preset("quick")
    assert quick.mass_scales == [1.0, 2.0, 3.0] and len(quick.seeds) >= 3 and quick.controllers is None
    paper = preset("paper")
    assert paper.figures and paper.mass_scales[0] == 1.0 and paper.mass_scales[-1] == 3.0
    assert preset("quick") is not preset("quick")  # a fresh copy each time


def test_the_quick_preset_keeps_the_arm_short():
    """The arm: 2 s episodes on the first 2 seeds in the quick preset, the full protocol in the paper's."""
    quick, paper = preset("quick"), preset("paper")
    episodes = quick.episodes()
    arm = [e for e in episodes if e.env == "pdqp_gym/ArmTrack-v0"]
    assert arm and {e.seed for e in arm} == {0, 1} and all(e.env_kwargs == {"horizon": 2.0} for e in arm)
    assert {e.seed for e in episodes if e.env == "pdqp_gym/CartPoleTrack-v0"} == set(range(5))
    assert {e.seed for e in paper.episodes() if e.env == "pdqp_gym/ArmTrack-v0"} == set(range(10))
    with pytest.raises(SpecError, match="seed_limits"):
        Sweep(seed_limits={"ArmTrack-v0": 0}).episodes()
    assert Sweep.from_dict({"seed_limits": {"ArmTrack-v0": 1}}).seeds_for("pdqp_gym/ArmTrack-v0") == [0]
    # Seeds given explicitly run on every env.
    assert Sweep.from_dict({"seeds": "0-3"}, quick).seeds_for("pdqp_gym/ArmTrack-v0") == [0, 1, 2, 3]


def test_shipped_agents_are_listed_on_their_own_task_family_only():
    # Cart-pole agents trained on the tracking task run on regulation too (both list shipped agents).
    assert trained_on("residual_ppo", "cartpole") == "pdqp_gym/CartPoleTrack-v0"
    assert listed_on("residual_ppo", "cartpole", "pdqp_gym/CartPole-v0")
    # The v1 biped agents: on the pinned v0 and v1, not on the honest step or walk.
    assert trained_on("residual_ppo", "biped5") == "pdqp_gym/Biped5Step-v1"
    assert listed_on("residual_ppo", "biped5", "pdqp_gym/Biped5Step-v0")
    assert not listed_on("residual_ppo", "biped5", "pdqp_gym/Biped5Step-v2")
    assert not listed_on("residual_ppo", "biped5", "pdqp_gym/Biped5Walk-v0")
    # The walk's clf-mode agents: on the walk only.
    assert trained_on("residual_ppo_walk_clf_seed0", "biped5") == "pdqp_gym/Biped5Walk-v0"
    assert listed_on("residual_ppo_walk_clf_seed0", "biped5", "pdqp_gym/Biped5Walk-v0")
    assert not listed_on("residual_ppo_walk_clf_seed0", "biped5", "pdqp_gym/Biped5Step-v2")
    assert not listed_on("residual_ppo_walk_clf_seed0", "biped5", "pdqp_gym/Biped5Step-v1")
    # An unknown name has no export: listed by the env's own flag only.
    assert trained_on("no_such_agent", "biped5") is None
    assert not listed_on("no_such_agent", "biped5", "pdqp_gym/Biped5Step-v2")


def test_residual_bases_name_the_env_each_residual_id_wraps():
    import gymnasium as gym

    from pdqp_gym.wrappers.registration import RESIDUAL_BASES

    for residual_id, base_id in RESIDUAL_BASES.items():
        env = gym.make(residual_id)
        try:
            assert type(env.unwrapped.env.unwrapped) is env_class(base_id)
        finally:
            env.close()
