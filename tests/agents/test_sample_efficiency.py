"""benchmarks/sample_efficiency.py: which runs are done, resumed or new; bad files; the cumulative counts."""

from __future__ import annotations

import csv
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "sample_efficiency.py"
_SPEC = importlib.util.spec_from_file_location("sample_efficiency", SCRIPT)
se = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = se  # its dataclass resolves its annotations through sys.modules
_SPEC.loader.exec_module(se)

HEADER = ",".join(se.EVAL_COLUMNS) + "\n"


def fake_run(folder: Path, last_step: int | None, model: bool = True) -> Path:
    folder.mkdir(parents=True)
    (folder / "config.json").write_text("{}\n")
    if model:
        (folder / "model.zip").write_bytes(b"")
    if last_step is not None:
        rows = [f"{s},1.0,1.0,4,0.1,0.2,300.0,0,0,9000 9001 9002 9003\n" for s in (0, last_step)]
        (folder / "evaluations.csv").write_text(HEADER + "".join(rows))
    return folder


def test_states_and_the_queue(tmp_path):
    fake_run(se.run_dir(tmp_path, "raw", 1), last_step=100_352)  # finished
    fake_run(se.run_dir(tmp_path, "clf", 1), last_step=40_000)  # killed at 40 000 env steps
    fake_run(se.run_dir(tmp_path, "reference", 1), last_step=None, model=False)  # killed before a point
    assert se.state(se.run_dir(tmp_path, "raw", 1)) == "done"
    assert se.state(se.run_dir(tmp_path, "clf", 1)) == "partial"
    assert se.state(se.run_dir(tmp_path, "reference", 1)) == "partial"
    assert se.state(se.run_dir(tmp_path, "io_residual", 1)) == "new"
    assert se.queue(tmp_path, seeds=(1, 2), modes=("raw", "clf", "reference")) == [
        ("clf", 1), ("reference", 1), ("raw", 2), ("clf", 2), ("reference", 2),
    ]  # fmt: skip
    assert se.command(tmp_path, "clf", 1)[-1] == "--resume"  # continued, never restarted
    assert se.command(tmp_path, "reference", 1)[-1] == "--resume"
    fresh = se.command(tmp_path, "io_residual", 1)
    assert "--resume" not in fresh and fresh[fresh.index("--seed") + 1] == "1"
    assert fresh[fresh.index("--mode") + 1] == "io_residual" and fresh[fresh.index("--steps") + 1] == "100000"


def test_a_corrupt_curve_stops_the_study_with_its_name(tmp_path, capsys):
    folder = fake_run(se.run_dir(tmp_path, "raw", 1), last_step=100_352)
    with (folder / "evaluations.csv").open("a") as f:
        f.write("110000,1.0,1.0,4,0.1\n")  # torn row
    with pytest.raises(se.StudyError, match=r"evaluations.csv, line 4: not a learning-curve row"):
        se.state(folder)
    assert se.main(["evaluate", "--runs", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(folder / "evaluations.csv") in err and "delete" in err
    (folder / "evaluations.csv").write_text("step,rmse\n1,2\n")
    with pytest.raises(se.StudyError, match="is not a pdqp-train learning curve"):
        se.state(folder)


def test_cumulative_counts_on_a_grid():
    rows = [{"timesteps": 500, "failed": 1}, {"timesteps": 820, "failed": 0},
            {"timesteps": 1000, "failed": 1}, {"timesteps": 2500, "failed": 1}]  # fmt: skip
    grid = np.array([0, 499, 500, 1000, 2000, 3000])
    np.testing.assert_array_equal(se.cumulative(rows, "failed", grid), [0, 0, 1, 2, 2, 3])


@pytest.mark.expensive
def test_a_partial_run_is_resumed_from_its_checkpoint(tmp_path):
    """A finished 1024-step run asked for 2048: the study resumes it (its checkpoint and curve kept)."""
    se.train(tmp_path, seeds=(1,), modes=("raw",), parallel=1, steps=1024)
    folder = se.run_dir(tmp_path, "raw", 1)
    assert se.state(folder, 1024) == "done" and se.state(folder, 2048) == "partial"
    se.train(tmp_path, seeds=(1,), modes=("raw",), parallel=1, steps=2048)
    log = folder.with_suffix(".log").read_text()
    assert "resuming" in log and "from model_1024_steps.zip" in log
    assert [r["timesteps"] for r in se.read_curve(folder / "evaluations.csv")] == [0, 1024, 2048]
    attempts = json.loads((folder / "benchmark_run.json").read_text())["attempts"]
    assert [a["exit_code"] for a in attempts] == [0, 0] and "--resume" in attempts[1]["command"]
    rows = se.read_safety(folder / "training_safety.csv")
    assert sum(r["agent_steps"] for r in rows) == 2048


def test_evaluate_and_figure_on_fabricated_runs(tmp_path, monkeypatch):
    """Two seeds of two modes with known curves and training episodes: the table's mean ± 95 % t-interval
    and the totals are the hand-computed ones; the figure is written."""
    monkeypatch.setattr(se, "FIGURES", tmp_path / "figures")
    lines = {"mf_pdqp": {"rmse_mean": 0.2}, "mb_pdqp": {"rmse_mean": 0.1}}
    monkeypatch.setattr(se, "lines", lambda study: lines)
    (tmp_path / "figures").mkdir()
    final = {("raw", 1): 0.010, ("raw", 2): 0.014, ("reference", 1): 0.020, ("reference", 2): 0.020}
    for (mode, seed), rmse in final.items():
        folder = fake_run(se.run_dir(tmp_path / "runs", mode, seed), last_step=100_352)
        rows = [f"{s},1.0,1.0,4,0.1,0.2,300.0,{seed},0,9000\n" for s in range(0, 100_001, 10_000)]
        rows.append(f"100352,1.0,1.0,4,{rmse},0.2,300.0,0,0,9000\n")
        (folder / "evaluations.csv").write_text(HEADER + "".join(rows))
        fell = mode == "raw"
        safety = [",".join(se.SAFETY_COLUMNS) + "\n"]
        end = "-1,-1.0,fell,True" if fell else "100,0.5,time_limit,False"
        safety += [f"{500 * (k + 1)},0,500,{9000 if fell else 10000},{40 * seed if fell else 0},0,0,{end}\n"
                   for k in range(4)]  # fmt: skip
        (folder / "training_safety.csv").write_text("".join(safety))
    se.evaluate(tmp_path / "runs", seeds=(1, 2))
    text = (tmp_path / "figures" / f"{se.CARTPOLE.prefix}_summary.md").read_text()
    half = 12.706204736174707 * np.std([0.010, 0.014], ddof=1) / np.sqrt(2)  # t(0.975, 1) s / sqrt(n)
    assert f"| raw | 2 | 0.1000 ± 0.0000 | 0.1000 ± 0.0000 | 0.0120 ± {half:.4f} |" in text
    hits_half = 12.706204736174707 * np.std([160, 320], ddof=1) / np.sqrt(2)  # raw: 4·40 and 4·80 hits
    assert f"| 4 ± 0 | 4.0 ± 0.0 | 4.0 ± 0.0 | 240 ± {hits_half:.0f} | — | — |" in text
    assert "| reference | 2 | 0.1000 ± 0.0000 | 0.1000 ± 0.0000 | 0.0200 ± 0.0000 |" in text
    assert "| 0.0 ± 0.0 | 0.0 ± 0.0 | 0 ± 0 | 20.0 ± 0.0 | 0.5 |" in text  # 100 of 500 agent steps
    # the training episodes in detail: raw's 4 fell (the last ended at 2 000 env steps), reference's 4
    # completed (the first at 500); raw's torque-limit share is 4·40·seed of 2 inputs × 4 × 9 000 steps
    share = 100 * np.array([160, 320]) / (2 * 4 * 9000)
    share_half = 12.706204736174707 * np.std(share, ddof=1) / np.sqrt(2)
    assert f"| raw | 2 | 0.0 ± 0.0 | none / none | 2000 / 2000 | 500.0 ± 0.0 | {share.mean():.2f} ± " \
           f"{share_half:.2f} |" in text  # fmt: skip
    assert "| reference | 2 | 4.0 ± 0.0 | 500 / 500 | none / none | 500.0 ± 0.0 | 0.00 ± 0.00 |" in text
    titles = se.figure()
    assert len(titles) == 6 and not any("contact" in t for t in titles)  # the cart-pole has no contacts
    assert (tmp_path / "figures" / f"{se.CARTPOLE.prefix}.png").stat().st_size > 10_000
    se.evaluate(tmp_path / "runs", seeds=(1, 2), modes=("reference",))  # --modes: those modes' rows only
    text = (tmp_path / "figures" / f"{se.CARTPOLE.prefix}_summary.md").read_text()
    assert "| reference | 2 | 0.1000 ± 0.0000 | 0.1000 ± 0.0000 | 0.0200 ± 0.0000 |" in text
    assert "| raw | 2 |" not in text


def test_a_run_another_train_process_runs_is_left_to_it(tmp_path):
    """A live process training into a folder (its pid in running.pid, the folder on its command line) keeps
    that run out of the queue; a stale pid file does not."""
    import subprocess
    import sys
    import time

    folder = fake_run(se.run_dir(tmp_path, "clf", 1), last_step=40_000)
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", str(folder)])
    try:
        (folder / se.LOCK).write_text(f"{proc.pid}\n")
        for _ in range(100):  # until the child has exec'd (its command line names the folder)
            if se.running(folder):
                break
            time.sleep(0.05)
        assert se.running(folder) and se.queue(tmp_path, seeds=(1,), modes=("clf",)) == []
    finally:
        proc.kill()
        proc.wait()
    assert not se.running(folder) and se.queue(tmp_path, seeds=(1,), modes=("clf",)) == [("clf", 1)]
    (folder / se.LOCK).write_text("not a pid\n")
    assert not se.running(folder)


def _fabricate_biped(runs: Path) -> None:
    """reference and raw, seeds 1 and 2, curves every 20 000 env steps; raw's training episodes violate
    contact (30 · seed physics steps each) and fail, reference's complete their step."""
    for mode in ("reference", "raw"):
        for seed in (1, 2):
            folder = fake_run(se.run_dir(runs, mode, seed), last_step=100_352)
            rows = [f"{s},1.0,1.0,4,0.1,0.2,3.0,0,{seed},9000\n" for s in range(0, 100_000, 20_000)]
            rows.append(f"100352,1.0,1.0,4,{0.05 if mode == 'raw' else 0.04},0.2,3.0,0,0,9000\n")
            (folder / "evaluations.csv").write_text(HEADER + "".join(rows))
            raw = mode == "raw"
            end = "-1,-1.0,slip,True" if raw else "0,0.0,step_complete,False"
            safety = [",".join(se.SAFETY_COLUMNS) + "\n"]
            safety += [f"{25 * (k + 1)},0,25,1000,{7 if raw else 0},{30 * seed if raw else 0},0,{end}\n"
                       for k in range(4)]  # fmt: skip
            (folder / "training_safety.csv").write_text("".join(safety))


def test_the_biped_study_counts_contact_violations(tmp_path, monkeypatch):
    """The biped study's table has a contact column (Σ per run, mean ± t over seeds), its learning curve
    snaps to its 20 000-step grid, and its figure has the contact panel; the cart-pole study has none."""
    study = se.STUDIES["biped"]
    monkeypatch.setattr(se, "FIGURES", tmp_path / "figures")
    lines = {"mf_pdqp": {"rmse_mean": 0.13, "limit_hit_steps": 600, "failures": 4},
             "mb_pdqp": {"rmse_mean": 0.02, "limit_hit_steps": 200, "failures": 3}}  # fmt: skip
    monkeypatch.setattr(se, "lines", lambda study: lines)
    (tmp_path / "figures").mkdir()
    _fabricate_biped(tmp_path / "runs")
    se.evaluate(tmp_path / "runs", seeds=(1, 2), study=study)
    text = (tmp_path / "figures" / "sample_efficiency_biped_summary.md").read_text()
    assert "| held-out RMSE at 20k | at 60k | final (100 352) |" in text
    assert "training contact violations [physics steps] |" in text
    half = 12.706204736174707 * np.std([120, 240], ddof=1) / np.sqrt(2)  # raw: 4·30 and 4·60
    assert f"| 28 ± 0 | 180 ± {half:.0f} | — | — |" in text  # raw: 4·7 limit hits, then the contact column
    assert (
        "| reference | 2 | 0.1000 ± 0.0000 | 0.1000 ± 0.0000 | 0.0400 ± 0.0000 | 0 / 0 | 4 ± 0 | 0.0 ± 0.0 |"
        in text
    )
    grid = list(
        csv.DictReader((tmp_path / "figures" / "sample_efficiency_biped_training_cumulative.csv").open())
    )
    assert [float(r["contact_violations"]) for r in grid if r["mode"] == "raw" and r["seed"] == "2"][
        -1
    ] == 240
    curves = list(csv.DictReader((tmp_path / "figures" / "sample_efficiency_biped_curves.csv").open()))
    assert sorted({int(r["timesteps"]) for r in se._snap(curves, study.eval_every)}) == [
        0, 20_000, 40_000, 60_000, 80_000, 100_352]  # fmt: skip
    titles = se.figure(study)
    assert "training contact violations" in titles and len(titles) == 7
    assert (tmp_path / "figures" / "sample_efficiency_biped.png").stat().st_size > 10_000


def test_the_studies_commands(tmp_path):
    """Each study's pdqp-train command: its env, algorithm, learning-curve interval and cap."""
    sac = se.command(tmp_path, "clf", 0, study=se.STUDIES["cartpole_sac"])
    assert sac[sac.index("--algo") + 1] == "sac" and sac[sac.index("--max-minutes") + 1] == "40"
    assert "--eval-every" not in sac and sac[sac.index("--env") + 1] == "pdqp_gym/CartPoleTrackResidual-v0"
    biped = se.command(tmp_path, "raw", 2, study=se.STUDIES["biped"])
    assert biped[biped.index("--env") + 1] == "pdqp_gym/Biped5StepResidual-v1"
    assert biped[biped.index("--eval-every") + 1] == "20000" and biped[biped.index("--mode") + 1] == "raw"
    assert biped[biped.index("--seed") + 1] == "2" and biped[biped.index("--algo") + 1] == "ppo"
    arm = se.command(tmp_path, "io_residual", 1, study=se.STUDIES["arm"])
    assert arm[arm.index("--env") + 1] == "pdqp_gym/ArmTrackResidual-v0" and "--eval-every" not in arm
    assert arm[arm.index("--mode") + 1] == "io_residual" and arm[arm.index("--steps") + 1] == "100000"
    clf_reward = se.command(tmp_path, "raw_clfreward", 0, study=se.STUDIES["arm"])
    assert clf_reward[clf_reward.index("--env-kwargs") + 1] == '{"reward":"clf"}'
    arm_sac = se.command(tmp_path, "clf", 2, study=se.STUDIES["arm_sac"])
    assert arm_sac[arm_sac.index("--algo") + 1] == "sac" and arm_sac[arm_sac.index("--mode") + 1] == "clf"
    assert arm_sac[arm_sac.index("--env") + 1] == "pdqp_gym/ArmTrackResidual-v0"
    assert se.STUDIES["arm_sac"].seeds == (0, 1, 2) and list(se.STUDIES["arm_sac"].modes) == list(
        se.STUDIES["arm"].modes
    )
    # SAC on the biped: the PPO biped study's command but for the algorithm and a 60-minute guard
    biped_sac = se.command(tmp_path, "clf", 0, study=se.STUDIES["biped_sac"])
    biped_ppo = se.command(tmp_path, "clf", 0, study=se.STUDIES["biped"])
    minutes = biped_ppo.index("--max-minutes") + 1
    assert biped_sac == [{"ppo": "sac", "40": "60"}.get(a, a) if i in (4, minutes) else a
                         for i, a in enumerate(biped_ppo)]  # fmt: skip
    assert biped_ppo[4] == "ppo" and se.STUDIES["biped_sac"].seeds == (0, 1, 2)
    assert (
        "SAC, 100 000 env steps" in se.STUDIES["biped_sac"].legend
        and "PPO" not in se.STUDIES["biped_sac"].legend
    )
    # the CLF-shaped plain agent under SAC: PPO's arm command but for the algorithm
    sac_clf_reward = se.command(tmp_path, "raw_clfreward", 0, study=se.STUDIES["arm_sac"])
    swapped = [("sac" if a == "ppo" else a) for a in clf_reward]
    assert sac_clf_reward == swapped and sac_clf_reward[sac_clf_reward.index("--mode") + 1] == "raw"


def test_snap_keeps_an_exact_final_point():
    """SAC's runs end at exactly 100 000 env steps: the final point stays there (not at PPO's 100 352)."""
    rows = [{"mode": "raw", "seed": 0, "timesteps": t} for t in (0, 50_000, 90_000, 100_000)]
    assert [r["timesteps"] for r in se._snap(rows)] == [0, 50_000, 90_000, 100_000]
    rows += [{"mode": "clf", "seed": 0, "timesteps": t} for t in (0, 86_000, 100_287)]  # a resumed PPO run
    assert [r["timesteps"] for r in se._snap(rows) if r["mode"] == "clf"] == [0, 100_287]
    assert [r["timesteps"] for r in se._snap(rows) if r["mode"] == "raw"][-1] == 100_287  # one final point


def test_heldout_summary_by_training_seed():
    """Steps, checks, contact violations and limit hits are summed per training seed, then mean ± t; a
    controller (training seed −1) is one number."""

    def row(name, seed, steps, hits):
        return {
            "controller": name,
            "training_seed": seed,
            "split": "test",
            "steps": steps,
            "limit_hits": hits,
            "independent_check": "passed" if steps else "",
            "contact_violations": 1 - steps,
            "rmse": 0.1,
        }

    rows = [row("mf_pdqp", -1, 1, 10), row("mf_pdqp", -1, 0, 20)]
    rows += [row("reference", s, k, 5) for s, ks in ((0, (1, 1)), (1, (1, 0))) for k in ks]
    text = se.heldout_summary(rows)
    assert "| mf_pdqp | — | test | 2 | 1 | 1 | 1 | 30 | 0.1000 |" in text
    half = 12.706204736174707 * np.std([2, 1], ddof=1) / np.sqrt(2)
    assert (
        f"| reference | 2 | test | 2 | 1.5 ± {half:.1f} | 1.5 ± {half:.1f} | 0.5 ± {half:.1f} | 10 ± 0 |"
        in text
    )


def test_bad_study_arguments(capsys):
    with pytest.raises(SystemExit):
        se.main(["evaluate", "--study", "walk"])
    assert "invalid choice: 'walk'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        se.main(["train", "--study", "biped", "--modes", "raw_clfreward"])
    assert "--modes must be among reference, raw, clf, io_residual" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        se.main(["train", "--seeds", "1,two"])
    assert "--seeds must be comma-separated integers" in capsys.readouterr().err


def test_the_cartpole_heldout_pairs_each_episode_with_mf_pdqp():
    """The cart-pole's held-out table: per training seed the mean RMSE, the episodes below mf_pdqp's on the
    same case and the worst paired change, then mean ± t over seeds."""

    def row(name, seed, case, rmse):
        return {
            "controller": name,
            "training_seed": seed,
            "split": "test",
            "mass_scale": 2.0,
            "seed": case,
            "rmse": rmse,
            "limit_hits": 0,
            "success": True,
        }

    rows = [row("mf_pdqp", -1, 10000, 0.2), row("mf_pdqp", -1, 10001, 0.1)]
    rows += [row("clf", 0, 10000, 0.02), row("clf", 0, 10001, 0.12)]  # −90 %, +20 %
    rows += [row("clf", 1, 10000, 0.02), row("clf", 1, 10001, 0.05)]  # −90 %, −50 %
    se.paired(rows)
    assert [r["better_than_mf"] for r in rows[2:]] == [1, 0, 1, 1]
    text = se.heldout_summary(rows, se.CARTPOLE_COLUMNS)
    assert "| mf_pdqp | — | test | 2 | 0.1500 | 0 | 0.0 | 0 | 0 |" in text
    t = 12.706204736174707  # t(0.975, 1)
    rmse, worst = t * np.std([0.07, 0.035], ddof=1) / np.sqrt(2), t * np.std([20, -50], ddof=1) / np.sqrt(2)
    assert f"| clf | 2 | test | 2 | 0.0525 ± {rmse:.4f} | 1.5 ± 6.4 | -15.0 ± {worst:.1f} | 0 ± 0 |" in text


def test_the_arm_heldout_counts_completed_episodes_and_their_time():
    """The arm's held-out table: episodes completed by the env's own rule (horizon and final tolerance, not
    the horizon alone), the mean time before the end, the RMSE of the completed episodes only (— where none
    completed), the limit joint-steps."""

    def row(name, seed, case, rmse, t_final, ok, horizon=None):
        return {"controller": name, "training_seed": seed, "split": "test", "payload_mass": 1.5,
                "seed": case, "rmse": rmse, "t_final": t_final, "env_success": ok,
                "success": ok if horizon is None else horizon, "limit_hits": 3}  # fmt: skip

    rows = [row("mf_pdqp", -1, 10000, 0.01, 0.18, False), row("mf_pdqp", -1, 10001, 0.05, 10.0, True)]
    rows += [row("mb_pdqp", -1, c, 0.002, 0.05, False) for c in (10000, 10001)]
    # seed 0: one completed (RMSE 0.03), one at 10 s but 0.4 rad off (the horizon reached, not completed)
    rows += [row("reference", 0, 10000, 0.03, 10.0, True), row("reference", 0, 10001, 0.2, 10.0, False, True)]
    rows += [row("reference", 1, 10000, 0.02, 10.0, True), row("reference", 1, 10001, 0.04, 4.0, False)]
    text = se.heldout_summary(rows, se.ARM_COLUMNS)
    assert "| mf_pdqp | — | test | 2 | 1 | 5.09 | 0.0500 | 6 |" in text  # the 0.18-s episode's 0.01 left out
    assert "| mb_pdqp | — | test | 2 | 0 | 0.05 | — | 6 |" in text
    t = 12.706204736174707  # t(0.975, 1); per seed: 1 and 1 completed, 10.0 and 7.0 s, RMSE 0.03 and 0.02
    time_, rmse = (t * np.std(v, ddof=1) / np.sqrt(2) for v in ([10.0, 7.0], [0.03, 0.02]))
    expected = f"| reference | 2 | test | 2 | 1.0 ± 0.0 | 8.50 ± {time_:.2f} | 0.0250 ± {rmse:.4f} | 6 ± 0 |"
    assert expected in text


def test_heldout_keeps_the_modes_it_does_not_run_again(tmp_path, capsys):
    """``heldout --modes clf`` keeps the earlier CSV's rows of the other modes when the controllers'
    episodes are unchanged, and refuses to mix them when a controller's episode changed."""
    study = se.STUDIES["arm"]

    def row(name, seed, rmse, hits=3):
        return {"controller": name, "training_seed": seed, "split": "test", "payload_mass": 1.5,
                "seed": 10000, "rmse": rmse, "limit_hits": hits}  # fmt: skip

    path = tmp_path / "heldout.csv"
    se.ra.write_csv(path, [row("mf_pdqp", -1, 0.05), row("reference", 0, 0.03), row("clf", 0, 0.02)])
    key = "payload_mass"
    kept = se.kept_heldout(path, [row("mf_pdqp", -1, 0.05), row("clf", 0, 0.01)], study, key)
    assert [(r["controller"], r["rmse"]) for r in kept] == [("reference", "0.03")]
    assert "kept 1 held-out episodes of reference" in capsys.readouterr().out
    with pytest.raises(se.StudyError, match="mf_pdqp's held-out episodes differ"):
        se.kept_heldout(path, [row("mf_pdqp", -1, 0.05, hits=4), row("clf", 0, 0.01)], study, key)
    other_case = {**row("mf_pdqp", -1, 0.05), key: 2.5}  # another payload: other cases
    with pytest.raises(se.StudyError, match="other cases or outcomes"):
        se.kept_heldout(path, [other_case, row("clf", 0, 0.01)], study, key)
    nan = tmp_path / "nan.csv"  # an unchanged NaN RMSE is the same episode
    se.ra.write_csv(nan, [row("mf_pdqp", -1, float("nan")), row("reference", 0, 0.03)])
    assert len(se.kept_heldout(nan, [row("mf_pdqp", -1, float("nan")), row("clf", 0, 0.01)], study, key)) == 1
    assert se.kept_heldout(tmp_path / "absent.csv", [row("clf", 0, 0.01)], study, key) == []


def test_the_heldout_report_prints_each_training_seed_from_the_csv(tmp_path, monkeypatch, capsys):
    """``heldout-report`` rewrites the held-out markdown from the CSV alone: the mean ± t table, then one row
    per mode, training seed and split with the numbers that table summarises; no CSV is a clear error."""
    study = se.STUDIES["arm"]
    monkeypatch.setattr(se, "FIGURES", tmp_path)
    with pytest.raises(se.StudyError, match="run `heldout --study arm` first"):
        se.heldout_report(study)

    def row(name, seed, case, ok, rmse):
        return {"controller": name, "training_seed": seed, "split": "test", "payload_mass": 1.5,
                "seed": case, "rmse": rmse, "t_final": 10.0 if ok else 0.2, "env_success": ok,
                "success": ok, "limit_hits": 2}  # fmt: skip

    rows = [row("mf_pdqp", -1, c, False, 0.5) for c in (10000, 10001)]
    rows += [row("clf", 0, 10000, True, 0.03), row("clf", 0, 10001, True, 0.05)]
    rows += [row("clf", 1, 10000, True, 0.02), row("clf", 1, 10001, False, 0.4)]
    rows += [row("raw", s, c, False, 0.9) for s in (0, 1) for c in (10000, 10001)]
    se.ra.write_csv(tmp_path / f"{study.prefix}_heldout.csv", rows)
    text = se.heldout_report(study)
    assert (tmp_path / f"{study.prefix}_heldout.md").read_text() == text + "\n"
    assert "| clf | 2 | test | 2 | 1.5 ± " in text  # 2 and 1 completed: the interval over the two seeds
    assert "| clf | 0 | test | 2 | 2 | 10.00 | 0.0400 | 4 |" in text
    assert "| clf | 1 | test | 2 | 1 | 5.10 | 0.0200 | 4 |" in text
    assert "| mf_pdqp | -1 |" not in text and capsys.readouterr().out.strip() == text
    assert se.heldout_per_seed([r for r in rows if r["controller"] == "mf_pdqp"], se.ARM_COLUMNS) == ""
    # raw misses both cases on both seeds; clf does 10000 on both seeds, 10001 on one only: not listed.
    assert "- raw: 2 of 2: 1.50 (10000; done by clf), 1.50 (10001; done by none)" in text
    assert "- clf:" not in text
    many = [{**r, "seed": r["seed"] + 100 * k} for k in range(6) for r in rows if r["controller"] == "raw"]
    assert se.missed_by_every_seed(many, se.HELDOUT_SUCCESS["arm"], "payload_mass") == "- raw: 12 of 12"


def test_compare_divides_the_first_completed_episodes_seed_by_seed(tmp_path, monkeypatch):
    """``compare``: per (mode, seed) both studies trained, the first completed training episode's env step
    under each and their quotient; a run with none has no quotient; a missing or old CSV is a clear error."""
    monkeypatch.setattr(se, "FIGURES", tmp_path)
    arm, sac = se.STUDIES["arm"], se.STUDIES["arm_sac"]
    with pytest.raises(se.StudyError, match="run `evaluate --study arm` first"):
        se.compare(arm, sac)

    def row(mode, seed, first, done):
        return {"mode": mode, "seed": seed, "first_completed_at": first, "completed_episodes": done}

    se.ra.write_csv(tmp_path / f"{arm.prefix}_training_safety.csv",
                    [row("clf", 0, 60000, 30), row("clf", 1, 80000, 10), row("raw", 0, float("nan"), 0),
                     row("clf", 2, 50000, 5), row("reference", 0, 3000, 2)])  # fmt: skip
    se.ra.write_csv(tmp_path / f"{sac.prefix}_training_safety.csv",
                    [row("clf", 0, 8000, 170), row("clf", 1, 5000, 160), row("raw", 0, 4000, 1),
                     row("reference", 0, 24000, 9), row("io_residual", 0, float("nan"), 0)])  # fmt: skip
    text = se.compare(arm, sac)
    assert "| reference | 0 | 3000 | 24000 | 0.125× | 2 | 9 |" in text and text.endswith(
        "- reference: 0.125× over 1 seed"
    )
    assert "| clf | 0 | 60000 | 8000 | 7.5× | 30 | 170 |" in text
    assert "| clf | 1 | 80000 | 5000 | 16.0× | 10 | 160 |" in text
    assert "| raw | 0 | none | 4000 | — | 0 | 1 |" in text
    assert "| clf | 2 |" not in text  # SAC has no seed 2
    assert "- clf: 7.5–16.0× over 2 seeds" in text
    assert se.main(["compare", "--study", "arm", "--against", "arm_sac"]) == 0
    with pytest.raises(SystemExit) as exit_info:  # argparse: compare without --against
        se.main(["compare", "--study", "arm"])
    assert exit_info.value.code == 2
    se.ra.write_csv(tmp_path / f"{sac.prefix}_training_safety.csv", [{"mode": "clf", "seed": 0, "falls": 3}])
    with pytest.raises(se.StudyError, match="predates its first_completed_at column"):
        se.compare(arm, sac)
    se.ra.write_csv(tmp_path / f"{sac.prefix}_training_safety.csv", [row("io_residual", 0, 1, 1)])
    with pytest.raises(se.StudyError, match="no \\(mode, training seed\\) in common"):
        se.compare(arm, sac)
