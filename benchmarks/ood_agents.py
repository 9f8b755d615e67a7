"""The shipped cart-pole agents out of distribution: per-link model errors, friction, weak motors, latency,
pushes and sensor noise, next to the QPs they sit on.

    python benchmarks/ood_agents.py [--workers 2] [--out pdqp-results/ood_agents]

The agents were trained on ``CartPoleTrackResidual-v0``, where the only model error is one mass scale
~ U(1, 3) on every link. Here each episode of ``CartPoleTrack-v0`` (10 s, 1 kHz) has the mass scale 2
(the middle of that range) and, on top, one axis of :mod:`pdqp_gym.evaluation.robustness` at each of its
magnitudes (one axis at a time; magnitude 0 is the nominal point):

- ``link_mass``: each link's mass and inertia × U(1 − a, 1 + a), a = 0.1, 0.25, 0.5;
- ``friction``: Coulomb friction f·u_max and viscous friction on every actuated joint, f = 0.01–0.1;
- ``motor_strength``: each motor's strength U(g, 1), g = 0.9, 0.8, 0.7;
- ``latency``: the torques act 1 or 2 control steps late;
- ``push``: one 0.1 s push at t = 0.1 s that changes the robot's speed by Δv = 0.05–0.2 m/s, and by
  0.5, 1 and 2 m/s (:data:`EXTRA_PUSHES`);
- ``sensor_noise``: measured q with N(0, σ²), q̇ with N(0, (10σ/s)²), σ = 0.001–0.01.

Seeds 10000–10004: never used in training (the agents trained on seeds 0…, their learning curves used
9000–9003). Controllers: the QPs (``mf_pdqp``, ``mb_pdqp``, ``io_qp``, ``robust_io_qp``) and every shipped
cart-pole agent (:data:`AGENTS`). The sweep runs through ``pdqp-eval``'s runner, so a killed run resumes
where it stopped.

It writes into ``docs/figures/``: ``ood_agents_cartpole.md`` (the per-axis tables of
:func:`pdqp_gym.evaluation.robustness.markdown` and, first, the degradation table: the mean RMSE at each
axis's largest magnitude divided by the same controller's nominal RMSE, and the success rate there) and
``ood_agents_cartpole.png`` (RMSE against magnitude, one panel per axis, one line per controller, 95 %
t-bands over the seeds). The degradation table also counts the points (axis × magnitude) at which a
controller's mean RMSE is below ``mf_pdqp``'s, the QP the agents were trained on. The last line is the
anchor comparison: the number of axes on which each agent degrades less (smaller ratio) than ``mf_pdqp``.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from pdqp_gym.evaluation import robustness  # noqa: E402
from pdqp_gym.evaluation.plots import unique_legend  # noqa: E402
from pdqp_gym.evaluation.runner import run_sweep  # noqa: E402
from pdqp_gym.evaluation.spec import Sweep  # noqa: E402
from pdqp_gym.evaluation.storage import CONFIGS, load_results, read_configs  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "figures"
ENV = "pdqp_gym/CartPoleTrack-v0"
QPS = ["mf_pdqp", "mb_pdqp", "io_qp", "robust_io_qp"]
AGENTS = ["residual_ppo", "residual_ppo_torque", "residual_ppo_raw", "residual_ppo_clf",
          "residual_ppo_io_residual", "residual_ppo_raw_clfreward"]  # fmt: skip
"""The shipped cart-pole agents (``agents/data/cartpole``)."""
ANCHOR = "mf_pdqp"
SEEDS = [10000, 10001, 10002, 10003, 10004]
MASS_SCALE = 2.0
EXTRA_PUSHES = (0.5, 1.0, 2.0)
"""Push magnitudes Δv [m/s] beyond the robustness preset's (0.05–0.2), which barely move the cart-pole."""


def sweep() -> Sweep:
    """The study's sweep (module docstring)."""
    return Sweep(
        name="ood_agents",
        controllers=QPS + AGENTS,
        envs=[ENV],
        mass_scales=[MASS_SCALE],
        seeds=list(SEEDS),
        variants=robustness.variants(envs=(ENV,))
        + [robustness.variant("push", m, ENV) for m in EXTRA_PUSHES],
    )


def degradation(table: pd.DataFrame) -> pd.DataFrame:
    """Per controller and axis: the mean RMSE at the axis's largest (furthest from nominal) magnitude over the
    nominal one, and the success rate there."""
    rows = []
    for axis in robustness.AXES:
        t = table[table["axis"] == axis]
        nominal = robustness.NOMINAL[axis]
        worst = max(t["magnitude"], key=lambda m: abs(m - nominal))
        for entry, g in t.groupby("entry"):
            base = g[g["magnitude"] == nominal].iloc[0]
            far = g[g["magnitude"] == worst].iloc[0]
            rows.append({"entry": entry, "axis": axis, "magnitude": worst, "rmse_nominal": base.rmse_mean,
                         "rmse": far.rmse_mean, "ratio": far.rmse_mean / base.rmse_mean,
                         "success_rate": far.success_rate})  # fmt: skip
    return pd.DataFrame(rows)


def figure(table: pd.DataFrame, path: Path) -> Path:
    """RMSE against magnitude, one panel per axis, one line per controller (QPs dashed), 95 % bands."""
    axes_names = list(robustness.AXES)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    for ax, axis in zip(axes.flat, axes_names):
        t = table[table["axis"] == axis]
        for entry, g in t.groupby("entry"):
            g = g.sort_values("magnitude")
            style = "--" if entry in QPS else "-"
            (line,) = ax.plot(g["magnitude"], g["rmse_mean"], style, marker="o", ms=3, label=entry)
            low = (g["rmse_mean"] - g["rmse_ci95"]).clip(lower=1e-6)
            ax.fill_between(g["magnitude"], low, g["rmse_mean"] + g["rmse_ci95"], color=line.get_color(),
                            alpha=0.12, lw=0)  # fmt: skip
        ax.set_yscale("log")
        ax.set_xlabel(robustness.AXES[axis][0])
        ax.set_ylabel("tracking RMSE [m, rad]")
        ax.grid(True, which="both", alpha=0.3)
    fig.legend(*unique_legend(axes.flat), loc="lower center", ncol=5)
    fig.suptitle(f"Cart-pole agents out of distribution (CartPoleTrack-v0, mass scale {MASS_SCALE:g}, "
                 f"held-out seeds {SEEDS[0]}–{SEEDS[-1]}; dashed: QPs)")  # fmt: skip
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=None, help="parallel episodes (default: all cores)")
    parser.add_argument("--out", default="pdqp-results/ood_agents", help="results folder (resumable)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()

    run_sweep(sweep(), args.out, workers=args.workers, progress=not args.no_progress, report=False,
              command=sys.argv)  # fmt: skip
    results = load_results(args.out)
    data = robustness.frame(results, read_configs(Path(args.out) / CONFIGS))
    tables = pd.concat([robustness.axis_table(data, axis).assign(axis=axis) for axis in robustness.AXES])
    deg = degradation(tables)

    order = QPS + AGENTS
    columns = list(robustness.AXES)
    wide = deg.pivot(index="entry", columns="axis", values="ratio").reindex(order)[columns]
    success = deg.pivot(index="entry", columns="axis", values="success_rate").reindex(order)[columns]
    worst = deg.groupby("axis")["magnitude"].first()
    points = tables.pivot_table(index=["axis", "magnitude"], columns="entry", values="rmse_mean")
    below = {e: int((points[e] < points[ANCHOR]).sum()) for e in order}
    hits = results.groupby("controller")["limit_hits"].sum()
    lines = ["# Cart-pole agents out of distribution", "",
             f"`python benchmarks/ood_agents.py`: CartPoleTrack-v0, mass scale {MASS_SCALE:g}, seeds "
             f"{SEEDS[0]}–{SEEDS[-1]}, {len(results)} episodes.", "",
             "## Degradation: mean RMSE at the axis's largest magnitude / nominal mean RMSE "
             "(success there)", "",
             "| controller | nominal RMSE | " + " | ".join(f"{a} ({worst[a]:g})" for a in columns)
             + f" | points below {ANCHOR} | limit joint-steps, all points |",
             "|---|---|" + "---|" * (len(columns) + 2)]  # fmt: skip
    nominal = deg.groupby("entry")["rmse_nominal"].first()
    for entry in order:
        cells = [f"{wide.loc[entry, a]:.2f}× ({100 * success.loc[entry, a]:.0f} %)"
                 if math.isfinite(wide.loc[entry, a]) else "–" for a in robustness.AXES]  # fmt: skip
        lines.append(f"| {entry} | {nominal[entry]:.4f} | " + " | ".join(cells)
                     + f" | {below[entry]}/{len(points)} | {hits[entry]} |")  # fmt: skip
    lines += ["", robustness.markdown(data).split("\n", 1)[1]]
    FIGURES.mkdir(parents=True, exist_ok=True)
    (FIGURES / "ood_agents_cartpole.md").write_text("\n".join(lines) + "\n")
    figure(tables, FIGURES / "ood_agents_cartpole.png")
    shutil.copy(Path(args.out) / "results.csv", FIGURES / "ood_agents_cartpole_episodes.csv")

    print("\n".join(lines[2 : 8 + len(order)]))
    better = {a: int((wide.loc[a] < wide.loc[ANCHOR]).sum()) for a in AGENTS}
    print(f"axes (of {len(robustness.AXES)}) on which each agent degrades less than {ANCHOR}: "
          + ", ".join(f"{a} {n}" for a, n in better.items()))  # fmt: skip


if __name__ == "__main__":
    main()
