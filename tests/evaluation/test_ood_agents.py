"""``benchmarks/ood_agents.py``: its sweep and its degradation table on a hand-made axis table."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pandas as pd
import pytest

from pdqp_gym.evaluation import robustness

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ood():
    spec = importlib.util.spec_from_file_location("ood_agents", ROOT / "benchmarks" / "ood_agents.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_sweep_covers_every_axis_magnitude_and_the_extra_pushes(ood):
    sweep = ood.sweep()
    points = {(v.axis, v.magnitude) for v in sweep.variants}
    expected = {("nominal", 0.0)} | {(a, float(m)) for a, (_, ms) in robustness.AXES.items() for m in ms}
    expected |= {("push", m) for m in ood.EXTRA_PUSHES}
    assert points == expected
    assert sweep.envs == [ood.ENV] and sweep.seeds == ood.SEEDS
    assert set(ood.AGENTS).isdisjoint(ood.QPS)


def test_degradation_is_the_furthest_magnitude_over_nominal(ood):
    rows = []
    for axis in robustness.AXES:
        nominal = robustness.NOMINAL[axis]
        for entry, base in (("a", 0.1), ("b", 0.02)):
            for k, m in enumerate([nominal, *robustness.AXES[axis][1]]):
                rows.append({"axis": axis, "entry": entry, "magnitude": float(m), "rmse_mean": base * (1 + k),
                             "success_rate": 1.0 - 0.25 * k})  # fmt: skip
    deg = ood.degradation(pd.DataFrame(rows)).set_index(["entry", "axis"])
    # link_mass: magnitudes 0, 0.1, 0.25, 0.5 -> the furthest is 0.5, at k = 3: ratio 4, success 0.25.
    assert deg.loc[("a", "link_mass"), "magnitude"] == 0.5
    assert deg.loc[("b", "link_mass"), "ratio"] == pytest.approx(4.0, rel=1e-12)
    assert deg.loc[("a", "link_mass"), "success_rate"] == pytest.approx(0.25)
    # motor_strength: nominal 1, magnitudes 0.9, 0.8, 0.7 -> the furthest from 1 is 0.7.
    assert deg.loc[("a", "motor_strength"), "magnitude"] == 0.7
    # latency has two magnitudes: ratio 3.
    assert deg.loc[("a", "latency"), "ratio"] == pytest.approx(3.0, rel=1e-12)
