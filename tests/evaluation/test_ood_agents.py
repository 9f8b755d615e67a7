"""``benchmarks/ood_agents.py``: its two studies' sweeps and its degradation table on a hand-made table."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import pandas as pd
import pytest

from pdqp_gym import baselines
from pdqp_gym.agents import registry
from pdqp_gym.evaluation import controllers, robustness

ROOT = Path(__file__).resolve().parents[2]
BIPED = "pdqp_gym/Biped5Step-v2"


@pytest.fixture(scope="module")
def ood():
    spec = importlib.util.spec_from_file_location("ood_agents", ROOT / "benchmarks" / "ood_agents.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


def test_sweep_covers_every_axis_magnitude_and_the_extra_pushes(ood):
    study = ood.STUDIES["cartpole"]
    sweep = ood.sweep()
    points = {(v.axis, v.magnitude) for v in sweep.variants}
    expected = {("nominal", 0.0)} | {(a, float(m)) for a, (_, ms) in robustness.AXES.items() for m in ms}
    expected |= {("push", m) for m in ood.EXTRA_PUSHES}
    assert points == expected
    assert sweep.name == "ood_agents" and sweep.envs == ["pdqp_gym/CartPoleTrack-v0"]
    assert sweep.seeds == ood.SEEDS and sweep.mass_scales == [2.0]
    assert sweep.controllers[:4] == ["mf_pdqp", "mb_pdqp", "io_qp", "robust_io_qp"]
    assert set(study.agents).isdisjoint(study.qps) and len(study.agents) == 6
    assert (
        study.command == "python benchmarks/ood_agents.py"
        and not study.success_per_magnitude
        and not study.success_panels
    )


def test_biped_sweep_is_the_honest_step_agent_next_to_the_qps_at_every_preset_point(ood):
    study = ood.STUDIES["biped5"]
    sweep = ood.sweep(study)
    assert sweep.name == "ood_agents_biped5" and sweep.envs == [BIPED]
    assert sweep.controllers == ["mf_pdqp", "mb_pdqp", "io_qp", "robust_io_qp", "residual_ppo_step_v2"]
    assert sweep.mass_scales == [2.0] and sweep.seeds == [10000, 10001, 10002, 10003, 10004]
    # every axis at the preset's magnitudes, and pushes of 0.3–1 m/s beyond them
    assert {(v.axis, v.magnitude) for v in sweep.variants} == {
        ("nominal", 0.0), ("link_mass", 0.1), ("link_mass", 0.25), ("link_mass", 0.5),
        ("friction", 0.01), ("friction", 0.03), ("friction", 0.1),
        ("motor_strength", 0.9), ("motor_strength", 0.8), ("motor_strength", 0.7),
        ("latency", 1.0), ("latency", 2.0), ("push", 0.05), ("push", 0.1), ("push", 0.2),
        ("sensor_noise", 0.001), ("sensor_noise", 0.003), ("sensor_noise", 0.01),
        ("push", 0.3), ("push", 0.5), ("push", 0.7), ("push", 1.0),
    }  # fmt: skip
    extra = {("push", m) for m in ood.BIPED_EXTRA_PUSHES}
    # the preset's points name the env; the extra pushes run on every env of the sweep, which is the biped
    assert all(
        v.envs == (BIPED,)
        for v in sweep.variants
        if v.axis != "nominal" and (v.axis, v.magnitude) not in extra
    )
    assert [v.envs for v in sweep.variants if (v.axis, v.magnitude) in extra] == [None] * 4
    # the biped's push: Δv M / 0.1 s on the torso, M = 2.6 kg (the nominal model); frictions of u_max = 5 N·m
    pushes = {v.magnitude: v.disturbance["push"]["force"] for v in sweep.variants if v.axis == "push"}
    assert pushes == {0.05: pytest.approx(1.3), 0.1: pytest.approx(2.6), 0.2: pytest.approx(5.2),
                      0.3: pytest.approx(7.8), 0.5: pytest.approx(13.0), 0.7: pytest.approx(18.2),
                      1.0: pytest.approx(26.0)}  # fmt: skip
    friction = next(v for v in sweep.variants if (v.axis, v.magnitude) == ("friction", 0.1))
    assert friction.model_error["coulomb_friction"] == pytest.approx(0.5)
    episodes, notes = sweep.plan()
    assert len(episodes) == 5 * 22 * 5 and notes == []
    assert (
        study.success_per_magnitude
        and study.success_panels
        and study.command == "python benchmarks/ood_agents.py --robot biped5"
    )


def test_biped_study_runs_the_agents_listed_on_its_env_and_the_registered_qps(ood):
    study = ood.STUDIES["biped5"]
    assert set(study.qps) <= set(baselines.available("biped5"))
    listed = [c for c in controllers.available("biped5", study.env) if c.startswith(registry.PREFIX)]
    assert list(study.agents) == listed == ["residual_ppo_step_v2"]
    assert registry.trained_on("residual_ppo_step_v2", "biped5") == study.env
    assert not registry.listed_on("residual_ppo", "biped5", study.env)  # a Biped5Step-v1 agent


def test_walk_study_runs_the_shipped_clf_walks_on_5_step_walks(ood):
    study = ood.STUDIES["biped5_walk"]
    listed = [c for c in controllers.available("biped5", study.env) if c.startswith(registry.PREFIX)]
    assert list(study.agents) == listed == [f"residual_ppo_walk_clf_seed{s}" for s in (0, 1, 2)]
    assert all(registry.trained_on(a, "biped5") == study.env for a in study.agents)
    sweep = ood.sweep(study)
    assert sweep.env_kwargs == {"Biped5Walk-v0": {"target_steps": 5}} and sweep.envs == [study.env]
    assert study.command == "python benchmarks/ood_agents.py --robot biped5_walk"
    assert ood.sweep(ood.STUDIES["biped5"]).env_kwargs == {}
    assert sweep.env_kwargs_for(study.env) == {"target_steps": 5}
    assert study.anchor == "mb_pdqp" and ood.STUDIES["biped5"].anchor == "mf_pdqp"  # the QP under the agents


def _axis_table() -> pd.DataFrame:
    rows = []
    for axis in robustness.AXES:
        nominal = robustness.NOMINAL[axis]
        for entry, base in (("a", 0.1), ("b", 0.02)):
            for k, m in enumerate([nominal, *robustness.AXES[axis][1]]):
                rows.append({"axis": axis, "entry": entry, "magnitude": float(m), "rmse_mean": base * (1 + k),
                             "success_rate": 1.0 - 0.25 * k})  # fmt: skip
    return pd.DataFrame(rows)


def test_degradation_is_the_furthest_magnitude_over_nominal(ood):
    deg = ood.degradation(_axis_table()).set_index(["entry", "axis"])
    # link_mass: magnitudes 0, 0.1, 0.25, 0.5 -> the furthest is 0.5, at k = 3: ratio 4, success 0.25.
    assert deg.loc[("a", "link_mass"), "magnitude"] == 0.5
    assert deg.loc[("b", "link_mass"), "ratio"] == pytest.approx(4.0, rel=1e-12)
    assert deg.loc[("a", "link_mass"), "success_rate"] == pytest.approx(0.25)
    # motor_strength: nominal 1, magnitudes 0.9, 0.8, 0.7 -> the furthest from 1 is 0.7.
    assert deg.loc[("a", "motor_strength"), "magnitude"] == 0.7
    assert deg.loc[("a", "motor_strength"), "magnitudes"] == (1.0, 0.9, 0.8, 0.7)
    # latency has two magnitudes: ratio 3.
    assert deg.loc[("a", "latency"), "ratio"] == pytest.approx(3.0, rel=1e-12)
    assert deg.loc[("a", "latency"), "successes"] == pytest.approx((1.0, 0.75, 0.5))


def test_the_biped_cell_gives_the_success_rate_at_every_magnitude_the_cartpole_at_the_largest(ood):
    deg = ood.degradation(_axis_table()).set_index(["entry", "axis"])
    row = deg.loc[("a", "link_mass")]
    assert ood._cell(row, per_magnitude=True) == "4.00× (100 / 75 / 50 / 25 %)"
    assert ood._cell(row, per_magnitude=False) == "4.00× (25 %)"
    assert ood._cell(row.copy().replace({4.0: float("nan")}), per_magnitude=True) == "–"


@pytest.mark.parametrize(("robot", "height"), [("cartpole", 935), ("biped5", 1870)])
def test_the_biped_figure_adds_a_success_row_under_each_rmse_row(ood, tmp_path, robot, height):
    import matplotlib.image

    table = _axis_table().assign(rmse_ci95=0.01, success_low=0.0, success_high=1.0)
    path = ood.figure(table, tmp_path / "f.png", ood.STUDIES[robot])
    assert matplotlib.image.imread(path).shape[:2] == (height, 1650)  # 110 dpi: 2 or 4 rows of 4.25 in
    # The panels follow success_panels alone, not the table's per-magnitude success.
    study = dataclasses.replace(ood.STUDIES[robot], success_per_magnitude=robot == "cartpole")
    path = ood.figure(table, tmp_path / "g.png", study)
    assert matplotlib.image.imread(path).shape[:2] == (height, 1650)
