"""pdqp-train: a short vectorised run with checkpoints, metadata, a learning curve and resume."""

from __future__ import annotations

import csv
import json
import time

import pytest

from pdqp_gym.agents import metadata
from pdqp_gym.agents.train import main, train

pytestmark = pytest.mark.expensive


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """SAC for 600 env steps on 2 SubprocVecEnv workers, then resumed to 800 (≤ 30 s in all)."""
    out = tmp_path_factory.mktemp("runs") / "sac"
    start = time.perf_counter()
    kwargs = dict(algo="sac", mode="reference", seed=3, out=out, n_envs=2, vec="subproc",
                  hyperparams={"learning_starts": 100, "buffer_size": 5_000, "batch_size": 64},
                  checkpoint_every=200, eval_every=300, eval_seeds=(9000,), progress_bar=False,
                  env_kwargs={"horizon": 2.0})  # fmt: skip
    first = train(total_timesteps=600, **kwargs)
    mid = metadata.read(first)
    resumed = train(total_timesteps=800, resume=True, **kwargs)
    return {"out": out, "first": mid, "final": resumed, "seconds": time.perf_counter() - start}


def test_checkpoints_and_the_final_model_carry_their_metadata(smoke_run):
    out = smoke_run["out"]
    zips = sorted(p.name for p in (out / "checkpoints").glob("model_*_steps.zip"))
    assert {
        "model_200_steps.zip",
        "model_400_steps.zip",
        "model_600_steps.zip",
        "model_800_steps.zip",
    } <= set(zips)
    buffers = list((out / "checkpoints").glob("model_replay_buffer_*_steps.pkl"))
    assert len(buffers) == 1  # only the newest replay buffer is kept
    meta = metadata.read(out / "checkpoints" / "model_400_steps.zip")
    assert meta["timesteps"] == 400 and meta["algo"] == "sac" and meta["seed"] == 3
    final = metadata.read(smoke_run["final"])
    assert final["timesteps"] == 800 and final["wrapper"]["mode"] == "reference"
    assert final["wrapper"]["policy_rate"] == 50.0 and final["env_id"] == "pdqp_gym/CartPoleTrackResidual-v0"
    assert final["versions"]["stable-baselines3"] != "not installed"
    config = json.loads((out / "config.json").read_text())
    assert config["hyperparameters"]["batch_size"] == 64 and config["hyperparameters"]["gamma"] == 0.98


def test_learning_curve_spans_both_processes(smoke_run):
    with (smoke_run["out"] / "evaluations.csv").open() as f:
        rows = list(csv.DictReader(f))
    steps = [int(r["timesteps"]) for r in rows]
    assert steps[0] == 0 and steps[-1] == 800 and steps == sorted(steps)
    wall = [float(r["wall_s"]) for r in rows]
    assert wall == sorted(wall)  # the resumed process continues the clock
    assert all(0.0 < float(r["rmse_mean"]) < 1.0 for r in rows)


def test_training_safety_spans_both_processes_and_matches_the_monitor(smoke_run):
    """Every env step of both processes is in one episode row; the finished ones are the Monitor's."""
    from pdqp_gym.agents.callbacks import read_safety

    out = smoke_run["out"]
    rows = read_safety(out / "training_safety.csv")
    assert sum(r["agent_steps"] for r in rows) == 800
    lengths = []
    for path in sorted((out / "monitor").glob("part*/*.monitor.csv")):
        with path.open() as f:
            next(f)  # the Monitor's JSON header line
            lengths += [int(r["l"]) for r in csv.DictReader(f)]
    finished = [r["agent_steps"] for r in rows if r["termination_reason"] != "unfinished"]
    assert sorted(finished) == sorted(lengths) and len(lengths) >= 8
    assert all(r["clf_relaxed_agent_steps"] >= 0 for r in rows)  # reference mode: a QP row is counted


def test_a_second_run_into_the_same_folder_refuses(smoke_run, capsys):
    code = main(["--algo", "sac", "--steps", "100", "--out", str(smoke_run["out"]), "--no-progress"])
    assert code == 2 and "already holds a run" in capsys.readouterr().err


def test_bad_cli_input_names_the_valid_choices(capsys):
    assert main(["--algo", "dqn"]) == 2
    assert "invalid choice: 'dqn'" in capsys.readouterr().err
    assert main(["--env-kwargs", "{mode: raw}"]) == 2
    assert "must be a JSON object" in capsys.readouterr().err
