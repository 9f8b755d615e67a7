"""benchmarks/sample_efficiency.py: which runs are done, resumed or new; bad files; the cumulative counts."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "sample_efficiency.py"
_SPEC = importlib.util.spec_from_file_location("sample_efficiency", SCRIPT)
se = importlib.util.module_from_spec(_SPEC)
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
    monkeypatch.setattr(se, "lines", lambda: {"mf_pdqp": 0.2, "mb_pdqp": 0.1, "io_qp": 0.15})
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
    text = (tmp_path / "figures" / f"{se.PREFIX}_summary.md").read_text()
    half = 12.706204736174707 * np.std([0.010, 0.014], ddof=1) / np.sqrt(2)  # t(0.975, 1) s / sqrt(n)
    assert f"| raw | 2 | 0.1000 ± 0.0000 | 0.1000 ± 0.0000 | 0.0120 ± {half:.4f} |" in text
    hits_half = 12.706204736174707 * np.std([160, 320], ddof=1) / np.sqrt(2)  # raw: 4·40 and 4·80 hits
    assert f"| 4 ± 0 | 4.0 ± 0.0 | 4.0 ± 0.0 | 240 ± {hits_half:.0f} | — | — |" in text
    assert "| reference | 2 | 0.1000 ± 0.0000 | 0.1000 ± 0.0000 | 0.0200 ± 0.0000 |" in text
    assert "| 0.0 ± 0.0 | 0.0 ± 0.0 | 0 ± 0 | 20.0 ± 0.0 | 0.5 |" in text  # 100 of 500 agent steps
    se.figure()
    assert (tmp_path / "figures" / f"{se.PREFIX}.png").stat().st_size > 10_000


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
