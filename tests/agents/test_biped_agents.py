"""benchmarks/biped_agents.py: the walk over training seeds, kept episodes of runs whose model is gone, and
the training record that outlives a run folder."""

from __future__ import annotations

import csv
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "biped_agents.py"
_SPEC = importlib.util.spec_from_file_location("biped_agents", SCRIPT)
ba = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = ba
_SPEC.loader.exec_module(ba)

T975_2 = 4.302652729911275  # Student t, 0.975 quantile, 2 degrees of freedom


def episode_row(controller: str, split: str, seed: int, steps: int, limit_hits: int, rmse: float,
                mass: float = 1.5) -> dict:  # fmt: skip
    return {"controller": controller, "split": split, "mass_scale": mass, "seed": seed,
            "end": "walked" if steps == 20 else "slip", "steps": steps, "t_end": 9.0, "step_rmse_mean": rmse,
            "rmse": rmse, "contact_violations": 10, "limit_hits": limit_hits, "physics_steps": 9000,
            "step_length_mean": 0.25, "step_duration_mean": 0.4, "independent_check": ""}  # fmt: skip


def fabricated(walks: dict[str, tuple[int, int, float]]) -> list[dict]:
    """Two test seeds, and one outside seed at two mass scales, per controller: (steps, limit hits,
    per-step RMSE) each."""
    rows = []
    for name, (steps, hits, rmse) in walks.items():
        rows += [episode_row(name, "test", s, steps, hits, rmse) for s in (10000, 10001)]
        rows += [episode_row(name, "outside", 10000, steps, hits, rmse, mass) for mass in (0.5, 3.5)]
    return rows


WALKS = {
    "mf_pdqp": (5, 100, 0.10),
    "mb_pdqp": (20, 50, 0.01),
    "residual_ppo_walk_long": (20, 90, 0.04),
    "residual_ppo_walk_long_seed1": (20, 120, 0.05),
    "residual_ppo_walk_long_seed2": (4, 60, 0.06),
}


def test_the_walk_over_training_seeds():
    """Each seed's row with its goals, then the mean ± 95 % t-interval over the three seeds and on how many
    seeds each goal is met; with one seed evaluated there is no table."""
    text = ba.over_seeds(ba.summarize(fabricated(WALKS)))
    # seed 1: 20 steps like mb_pdqp, −50 % RMSE, 2·120 = 240 limit joint-steps > mf_pdqp's 200: (c) missed
    assert "| tracking | 1 | test | 2/2 | 20.0 | 0.0500 | -50.0 % | 20 | 240 | met | met | missed |" in text
    # seed 2: 4 steps where mb_pdqp walks 20: (a) missed; −40 % RMSE: (b) met; 120 ≤ 200, 20 ≤ 20: (c) met
    assert "| tracking | 2 | test | 0/2 | 4.0 | 0.0600 | -40.0 % | 20 | 120 | missed | met | met |" in text
    steps = np.array([20.0, 20.0, 4.0])
    hits = np.array([180.0, 240.0, 120.0])
    cell = f"{steps.mean():.1f} ± {T975_2 * steps.std(ddof=1) / np.sqrt(3):.1f}"
    hits_cell = f"{hits.mean():.0f} ± {T975_2 * hits.std(ddof=1) / np.sqrt(3):.0f}"
    row = next(
        line for line in text.splitlines() if line.startswith("| tracking | mean ± 95 % CI (n = 3) | test")
    )
    assert f"| {cell} |" in row and f"| {hits_cell} |" in row
    assert row.endswith("| 2/3 seeds | 3/3 seeds | 2/3 seeds |")
    test_only = [r for r in fabricated(WALKS) if r["split"] == "test" or not r["controller"].endswith("d2")]
    two = ba.over_seeds(ba.summarize(test_only))  # outside: seed 2 absent, seeds 0 and 1 still summarised
    assert "| tracking | mean ± 95 % CI (n = 3) | test |" in two
    assert "| tracking | mean ± 95 % CI (n = 2) | outside |" in two
    one = {k: v for k, v in WALKS.items() if not k.endswith(("seed1", "seed2"))}
    assert ba.over_seeds(ba.summarize(fabricated(one))) == ""
    assert "limit-hit cost 1" not in text  # no run of that reward evaluated: no block
    # The limit-hit-cost walks get their own block beside the tracking reward's, from their own seeds only.
    costly = {**WALKS, "residual_ppo_walk_limitcost_seed0": (20, 80, 0.03),
              "residual_ppo_walk_limitcost_seed2": (20, 70, 0.05)}  # fmt: skip
    both = ba.over_seeds(ba.summarize(fabricated(costly)))
    assert (
        "| limit-hit cost 1 | 0 | test | 2/2 | 20.0 | 0.0300 | -70.0 % | 20 | 160 | met | met | met |" in both
    )
    row = next(line for line in both.splitlines() if line.startswith("| limit-hit cost 1 | mean ± 95 % CI"))
    assert row.startswith("| limit-hit cost 1 | mean ± 95 % CI (n = 2) | test | 2.0 ± 0.0 | 20.0 ± 0.0 |")
    assert row.endswith("| 2/2 seeds | 2/2 seeds | 2/2 seeds |")
    assert both.count("| tracking | mean ± 95 % CI (n = 3) | test |") == 1
    assert both.startswith("| family | training seed |")
    # The clf mode's walks are a third family, in the order of WALK_SEEDS.
    clf = {
        **costly,
        "residual_ppo_walk_clf_seed0": (20, 40, 0.008),
        "residual_ppo_walk_clf_seed1": (20, 60, 0.01),
    }
    three = ba.over_seeds(ba.summarize(fabricated(clf)))
    assert (
        "| clf mode, limit-hit cost 1 | 0 | test | 2/2 | 20.0 | 0.0080 | -92.0 % | 20 | 80 | met | met "
        "| met |" in three
    )
    assert three.index("| limit-hit cost 1 | mean") < three.index("| clf mode, limit-hit cost 1 | mean")


def _write_episodes(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def test_the_episodes_of_a_run_whose_model_is_gone_are_kept(tmp_path, monkeypatch, capsys):
    """A run not evaluated again keeps its rows, as long as the controllers' episodes are the ones it was
    compared with; when those changed, evaluation stops and names the runs it would mix."""
    monkeypatch.setattr(ba, "FIGURES", tmp_path)
    old = fabricated(WALKS)
    _write_episodes(tmp_path / "biped_agents_walk_episodes.csv", old)
    fresh = {name: [r for r in old if r["controller"] == name] for name in ("mf_pdqp", "mb_pdqp")}
    seed1 = "residual_ppo_walk_long_seed1"
    fresh[seed1] = [r for r in old if r["controller"] == seed1]
    kept = ba.kept_rows("walk", fresh)
    assert {r["controller"] for r in kept} == {"residual_ppo_walk_long", "residual_ppo_walk_long_seed2"}
    assert len(kept) == 8 and all(isinstance(r["limit_hits"], int) for r in kept)
    out = capsys.readouterr().out
    assert "kept 4 episodes of residual_ppo_walk_long from biped_agents_walk_episodes.csv" in out

    def one_changed(**change):  # mf_pdqp's episode at mass 0.5 outside only
        mf = [{**r, **change} if r["mass_scale"] == 0.5 else r for r in fresh["mf_pdqp"]]
        return {**fresh, "mf_pdqp": mf}

    for change in ({"steps": 6}, {"step_rmse_mean": 0.11}, {"limit_hits": 101}):
        with pytest.raises(RuntimeError, match="mf_pdqp's episodes differ .*residual_ppo_walk_long'"):
            ba.kept_rows("walk", one_changed(**change))


def test_the_training_record_outlives_the_run_folder(tmp_path, monkeypatch):
    """A run found on disk writes its row (steps from its model's metadata, episodes from its Monitor files);
    a run whose folder is gone keeps the row the CSV had."""
    from pdqp_gym.agents import metadata

    monkeypatch.setattr(ba, "FIGURES", tmp_path)
    (tmp_path / "biped_agents_training.csv").write_text(
        ",".join(ba.TRAINING_FIELDS)
        + "\nresidual_ppo_walk_long,walk,553908,1961.4,2118,3.20,1.88,1468,377.0\n"
    )
    run = tmp_path / "runs" / "residual_ppo_walk_long_seed1"
    (run / "monitor" / "part0").mkdir(parents=True)
    (run / "model.zip").write_bytes(b"")
    monitor = '#{"t_start": 0}\nr,l,t\n1.0,300,1.0\n2.0,500,2.0\n'
    (run / "monitor" / "part0" / "0.monitor.csv").write_text(monitor)
    (run / "benchmark_run.json").write_text(json.dumps({"wall_s": 1800.4, "load_before": "2.0",
                                                        "load_after": "2.1"}))  # fmt: skip
    (run / "training_safety.csv").write_text(  # two training episodes, one failed
        "timesteps,env,agent_steps,physics_steps,torque_limit_joint_steps,contact_violations,"
        "joint_range_violations,clf_relaxed_agent_steps,delta_max,termination_reason,failed\n"
        "300,0,300,6000,2400,10,0,0,0.0,slip,True\n800,0,500,10000,800,0,0,0,0.0,walked,False\n"
    )
    monkeypatch.setattr(metadata, "read", lambda path: {"timesteps": 552960, "train_wall_s": 1750.25})
    text = ba.training_record("walk", tmp_path / "runs")
    assert (
        "| residual_ppo_walk_long | 553908 | 1961.4 | 2118 | 3.20 → 1.88 | 1468 | 377.0 | — | — | — | — |"
        in text
    )
    # 3 200 of 4 × 16 000 joint-steps at a limit: 5.00 %; the failed episode slipped: 0 at the horizon
    assert (
        "| residual_ppo_walk_long_seed1 | 552960 | 1750.2 | 1800 | 2.0 → 2.1 | 2 | 400.0 | 1 | 0 | 5.00 | "
        "10 |" in text
    )
    rows = list(csv.DictReader((tmp_path / "biped_agents_training.csv").open()))
    assert [r["run"] for r in rows] == ["residual_ppo_walk_long", "residual_ppo_walk_long_seed1"]


def test_kept_episodes_compares_nan_as_nan_and_refuses_a_controller_it_did_not_see(
    tmp_path, monkeypatch, capsys
):
    """An unchanged controller episode with no completed step (NaN per-step RMSE, written as "nan") keeps the
    rows; a controller that the earlier CSV did not hold cannot vouch for them."""
    monkeypatch.setattr(ba, "FIGURES", tmp_path)
    old = fabricated(WALKS)
    old = [{**r, "step_rmse_mean": float("nan")} if r["controller"] == "mf_pdqp" else r for r in old]
    _write_episodes(tmp_path / "biped_agents_walk_episodes.csv", old)
    fresh = {name: [r for r in old if r["controller"] == name] for name in ("mf_pdqp", "mb_pdqp")}
    assert len(ba.kept_rows("walk", fresh)) == 12  # the three runs' 4 episodes each
    assert "kept 4 episodes of residual_ppo_walk_long_seed2" in capsys.readouterr().out
    without_mb = [r for r in old if r["controller"] != "mb_pdqp"]
    _write_episodes(tmp_path / "biped_agents_walk_episodes.csv", without_mb)
    with pytest.raises(RuntimeError, match="mb_pdqp's episodes differ .* evaluate those runs again"):
        ba.kept_rows("walk", fresh)


def test_each_run_is_loaded_with_its_own_algorithm():
    """A run's algorithm is its flags' --algo over COMMON's PPO: the SAC walks load as SAC agents."""
    assert ba.algo(ba.RUNS["residual_sac_walk_seed1"][1]) == "sac"
    assert ba.algo(ba.RUNS["residual_ppo_walk_clf_seed1"][1]) == "ppo"
    assert ba.algo([]) == "ppo" and ba.algo(["--algo", "td3"]) == "td3"
