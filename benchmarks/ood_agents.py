"""The shipped agents out of distribution: per-link model errors, friction, weak motors, latency, pushes and
sensor noise, next to the QPs they sit on, for the cart-pole or the biped.

    python benchmarks/ood_agents.py [--robot cartpole] [--workers 2] [--out pdqp-results/ood_agents]
    python benchmarks/ood_agents.py --robot biped5 [--workers 2] [--out pdqp-results/ood_agents_biped5]
    python benchmarks/ood_agents.py --robot biped5_walk [--workers 2]  # pdqp-results/ood_agents_biped5_walk

Each robot is one :class:`Study` (:data:`STUDIES`): an env, the QPs (``mf_pdqp``, ``mb_pdqp``, ``io_qp``,
``robust_io_qp``), the shipped agents evaluated there, mass scale 2 and the variants beyond the preset's.
Each episode has that mass scale (the middle of the agents' training range U(1, 3)) and, on top, one axis
of :mod:`pdqp_gym.evaluation.robustness` at each of its magnitudes (one axis at a time; magnitude 0 is the
nominal point):

- ``link_mass``: each link's mass and inertia × U(1 − a, 1 + a), a = 0.1, 0.25, 0.5;
- ``friction``: Coulomb friction f·u_max and viscous friction on every actuated joint, f = 0.01–0.1;
- ``motor_strength``: each motor's strength U(g, 1), g = 0.9, 0.8, 0.7;
- ``latency``: the torques act 1 or 2 control steps late;
- ``push``: one 0.1 s push at t = 0.1 s with the force Δv M / 0.1 s, M the nominal model's total mass
  (at mass scale 2 the robot's speed changes by Δv / 2), Δv = 0.05–0.2 m/s;
- ``sensor_noise``: measured q with N(0, σ²), q̇ with N(0, (10σ/s)²), σ = 0.001–0.01.

``cartpole`` (the default): ``CartPoleTrack-v0`` (10 s, 1 kHz) and every shipped cart-pole agent (trained
on ``CartPoleTrackResidual-v0``, where the only model error is the mass scale); pushes also of Δv = 0.5, 1
and 2 m/s (:data:`EXTRA_PUSHES`), since the preset's barely move the cart-pole.

``biped5``: ``Biped5Step-v2`` (one step of T = 0.4 s, at most 0.8 s, 1 kHz) and ``residual_ppo_step_v2``,
the one shipped biped agent listed there (trained on ``Biped5StepResidual-v1``, whose base env this is;
the ``Biped5Step-v1`` agents are not listed on it). Every axis applies to the biped: the frictions act
on its four actuated joints (not on the pin of the stance foot), the push on the torso, whose force
the env's ground reaction counts. An episode that ends before t = 0.1 s never feels the push, so its
push points repeat its nominal one. The preset's pushes already move the biped (Δv = 0.2 m/s, 5.2 N on
the torso for a quarter of the step, multiplies the agent's RMSE by 3.5), and a probe at 1 m/s (seeds
10000–10002) gave not one completed step, so the biped's extra pushes are 0.3, 0.5, 0.7 and 1 m/s
(:data:`BIPED_EXTRA_PUSHES`), to locate where each controller stops stepping, not the cart-pole's 2 m/s.
A step that is not completed is a failure, so the degradation
table gives the success rate (the env's ``is_success``: a completed honest step) at every magnitude of
each axis, not only at the largest.

``biped5_walk``: ``Biped5Walk-v0`` (floating base, PyBullet contact) walking 5 steps (the robustness preset's
walk length, :data:`WALK_STEPS`; the agents trained on 20-step walks), and the three shipped walk agents of
the ``clf`` mode (``residual_ppo_walk_clf_seed0``–``2``, trained on ``Biped5WalkResidual-v0``, whose base env
this is). The biped's axes, extra pushes and success table as for ``biped5``; a success is a walk of the 5
steps. The push at t = 0.1 s falls in the first step.

Seeds 10000–10004: never used in training (the agents trained on seeds 0…, their learning curves used
9000–9003). The sweep runs through ``pdqp-eval``'s runner, so a killed run resumes where it stopped.

It writes into ``docs/figures/``, ``<robot>`` being ``cartpole``, ``biped5`` or ``biped5_walk``:
``ood_agents_<robot>.md`` (the per-axis tables of :func:`pdqp_gym.evaluation.robustness.markdown` and,
first, the degradation table: the mean RMSE at each axis's largest magnitude divided by the same
controller's nominal RMSE, and the success rate there, or for the biped at each magnitude of the column's
header),
``ood_agents_<robot>.png`` (RMSE against magnitude, one panel per axis, one line per controller, 95 %
t-bands over the seeds; for the biped also the success rate, 95 % Wilson bands) and
``ood_agents_<robot>_episodes.csv`` (the sweep's ``results.csv``). The degradation table also counts the
points (axis × magnitude) at which a controller's mean RMSE is below the anchor's, the QP the agents sit
on (``Study.anchor``: ``mf_pdqp``; ``mb_pdqp`` for the walk's ``clf`` agents). The last line printed is the
anchor comparison: the number of axes on which each agent degrades less (smaller ratio) than the anchor.
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from pdqp_gym.evaluation import robustness  # noqa: E402
from pdqp_gym.evaluation.plots import unique_legend  # noqa: E402
from pdqp_gym.evaluation.presets import QUICK_WALK_STEPS  # noqa: E402
from pdqp_gym.evaluation.runner import run_sweep  # noqa: E402
from pdqp_gym.evaluation.spec import Sweep, short_env  # noqa: E402
from pdqp_gym.evaluation.storage import CONFIGS, load_results, read_configs  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FIGURES = ROOT / "docs" / "figures"
QPS = ("mf_pdqp", "mb_pdqp", "io_qp", "robust_io_qp")
SEEDS = [10000, 10001, 10002, 10003, 10004]
EXTRA_PUSHES = (0.5, 1.0, 2.0)
"""Push magnitudes Δv [m/s] beyond the robustness preset's (0.05–0.2), which barely move the cart-pole."""
WALK_STEPS = QUICK_WALK_STEPS
"""Steps per walk of the ``biped5_walk`` study (the robustness preset's, which is the quick preset's)."""
BIPED_EXTRA_PUSHES = (0.3, 0.5, 0.7, 1.0)
"""The biped's pushes beyond the preset's [m/s]: from the preset's largest, at which the agent still completes
every step, to 1 m/s, at which no controller did in a probe."""


@dataclass(frozen=True)
class Study:
    """What the script runs and writes for one robot (module docstring)."""

    robot: str
    title: str
    """The md's and the figure's title: "<title> out of distribution"."""
    env: str
    agents: tuple[str, ...]
    """The shipped agents (``agents/data/<robot>``) listed on ``env``."""
    extra_variants: tuple[tuple[str, float], ...] = ()
    """(axis, magnitude) points beyond the robustness preset's."""
    success_per_magnitude: bool = False
    """The degradation table's success rate at every magnitude of each axis (else at the largest only)."""
    success_panels: bool = False
    """The figure's success-rate panel under each RMSE panel."""
    rmse_unit: str = "m, rad"
    qps: tuple[str, ...] = QPS
    mass_scale: float = 2.0
    env_kwargs: tuple[tuple[str, object], ...] = ()
    """Keyword arguments of the env (pairs), e.g. the walk's length."""
    anchor: str = "mf_pdqp"
    """The QP the agents sit on: the degradation table's "points below" column and the last line compare
    with it."""
    name: str = "ood_agents"
    """The sweep's name, and the default results folder's."""

    @property
    def controllers(self) -> list[str]:
        return [*self.qps, *self.agents]

    @property
    def command(self) -> str:
        return "python benchmarks/ood_agents.py" + ("" if self.robot == DEFAULT else f" --robot {self.robot}")


DEFAULT = "cartpole"
STUDIES = {
    "cartpole": Study("cartpole", "Cart-pole agents", "pdqp_gym/CartPoleTrack-v0",
                      ("residual_ppo", "residual_ppo_torque", "residual_ppo_raw", "residual_ppo_clf",
                       "residual_ppo_io_residual", "residual_ppo_raw_clfreward"),
                      extra_variants=tuple(("push", m) for m in EXTRA_PUSHES)),
    "biped5": Study("biped5", "Biped agents", "pdqp_gym/Biped5Step-v2", ("residual_ppo_step_v2",),
                    extra_variants=tuple(("push", m) for m in BIPED_EXTRA_PUSHES),
                    success_per_magnitude=True, success_panels=True, rmse_unit="rad",
                    name="ood_agents_biped5"),
    "biped5_walk": Study("biped5_walk", "Biped walk agents", "pdqp_gym/Biped5Walk-v0",
                         tuple(f"residual_ppo_walk_clf_seed{s}" for s in (0, 1, 2)),
                         extra_variants=tuple(("push", m) for m in BIPED_EXTRA_PUSHES),
                         success_per_magnitude=True, success_panels=True, rmse_unit="rad",
                         env_kwargs=(("target_steps", WALK_STEPS),), anchor="mb_pdqp",
                         name="ood_agents_biped5_walk"),
}  # fmt: skip
"""The study of each robot."""


def sweep(study: Study = STUDIES[DEFAULT]) -> Sweep:
    """The study's sweep (module docstring)."""
    return Sweep(
        name=study.name,
        controllers=study.controllers,
        envs=[study.env],
        mass_scales=[study.mass_scale],
        seeds=list(SEEDS),
        env_kwargs={short_env(study.env): dict(study.env_kwargs)} if study.env_kwargs else {},
        variants=robustness.variants(envs=(study.env,))
        + [robustness.variant(axis, m, study.env) for axis, m in study.extra_variants],
    )


def degradation(table: pd.DataFrame) -> pd.DataFrame:
    """Per controller and axis: the mean RMSE at the axis's largest (furthest from nominal) magnitude over the
    nominal one, the success rate there, and the axis's magnitudes (nominal outward) with the success rate
    at each."""
    rows = []
    for axis in robustness.AXES:
        t = table[table["axis"] == axis]
        nominal = robustness.NOMINAL[axis]
        magnitudes = tuple(sorted(t["magnitude"].unique(), key=lambda m: abs(m - nominal)))
        worst = magnitudes[-1]
        for entry, g in t.groupby("entry"):
            at = g.drop_duplicates("magnitude").set_index("magnitude")
            base, far = at.loc[nominal], at.loc[worst]
            rows.append({"entry": entry, "axis": axis, "magnitude": worst, "rmse_nominal": base.rmse_mean,
                         "rmse": far.rmse_mean, "ratio": far.rmse_mean / base.rmse_mean,
                         "success_rate": far.success_rate, "magnitudes": magnitudes,
                         "successes": tuple(at["success_rate"].reindex(magnitudes))})  # fmt: skip
    return pd.DataFrame(rows)


def figure(table: pd.DataFrame, path: Path, study: Study = STUDIES[DEFAULT]) -> Path:
    """RMSE against magnitude, one panel per axis, one line per controller (QPs dashed), 95 % bands (cut at a
    tenth of the mean); with ``success_panels`` a success-rate panel under each."""
    rows = 4 if study.success_panels else 2
    fig, grid = plt.subplots(rows, 3, figsize=(15, 4.25 * rows))
    panels = grid.reshape(2, rows // 2, 3).transpose(1, 0, 2).reshape(rows // 2, 6)
    for col, axis in enumerate(robustness.AXES):
        t = table[table["axis"] == axis]
        for entry, g in t.groupby("entry"):
            g = g.sort_values("magnitude")
            style = "--" if entry in study.qps else "-"
            mean, half = g["rmse_mean"], g["rmse_ci95"]  # on the log axis, a band ends at a tenth of the mean
            curves = [("rmse_mean", (mean - half).clip(lower=mean / 10), mean + half)]
            if study.success_panels:
                curves.append(("success_rate", g["success_low"], g["success_high"]))
            for ax, (y, low, high) in zip(panels[:, col], curves):
                (line,) = ax.plot(g["magnitude"], g[y], style, marker="o", ms=3, label=entry)
                ax.fill_between(g["magnitude"], low, high, color=line.get_color(), alpha=0.12, lw=0)
        labels = ((f"tracking RMSE [{study.rmse_unit}]", "log"), ("success rate", "linear"))
        for ax, (ylabel, scale) in zip(panels[:, col], labels):
            ax.set_yscale(scale)
            ax.set_xlabel(robustness.AXES[axis][0])
            ax.set_ylabel(ylabel)
            ax.grid(True, which="both", alpha=0.3)
        if study.success_panels:
            panels[1, col].set_ylim(-0.05, 1.05)
    fig.legend(*unique_legend(panels[0]), loc="lower center", ncol=5)
    fig.suptitle(f"{study.title} out of distribution ({short_env(study.env)}, mass scale "
                 f"{study.mass_scale:g}, held-out seeds {SEEDS[0]}–{SEEDS[-1]}; dashed: QPs)")  # fmt: skip
    fig.tight_layout(rect=(0, 0.06 * 2 / rows, 1, 1 - 0.04 * 2 / rows))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _cell(row, per_magnitude: bool) -> str:
    if not math.isfinite(row.ratio):
        return "–"
    rates = row.successes if per_magnitude else (row.success_rate,)
    return f"{row.ratio:.2f}× ({' / '.join(f'{100 * s:.0f}' for s in rates)} %)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", choices=list(STUDIES), default=DEFAULT, help="the robot's study")
    parser.add_argument("--workers", type=int, default=None, help="parallel episodes (default: all cores)")
    parser.add_argument("--out", default=None, help="results folder (resumable; pdqp-results/<sweep name>)")
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()
    study = STUDIES[args.robot]
    out = Path(args.out or f"pdqp-results/{study.name}")

    run_sweep(sweep(study), out, workers=args.workers, progress=not args.no_progress, report=False,
              command=sys.argv)  # fmt: skip
    results = load_results(out)
    data = robustness.frame(results, read_configs(out / CONFIGS))
    tables = pd.concat([robustness.axis_table(data, axis).assign(axis=axis) for axis in robustness.AXES])
    deg = degradation(tables)

    order = study.controllers
    columns = list(robustness.AXES)
    wide = deg.pivot(index="entry", columns="axis", values="ratio").reindex(order)[columns]
    cells = deg.set_index(["entry", "axis"])
    shown = {a: g.iloc[0].magnitudes if study.success_per_magnitude else (g.iloc[0].magnitude,)
             for a, g in deg.groupby("axis")}  # fmt: skip
    points = tables.pivot_table(index=["axis", "magnitude"], columns="entry", values="rmse_mean")
    anchor = study.anchor
    below = {e: int((points[e] < points[anchor]).sum()) for e in order}
    hits = results.groupby("controller")["limit_hits"].sum()
    there = "success rate at each magnitude of the header" if study.success_per_magnitude else "success there"
    lines = [f"# {study.title} out of distribution", "",
             f"`{study.command}`: {short_env(study.env)}, mass scale {study.mass_scale:g}, seeds "
             f"{SEEDS[0]}–{SEEDS[-1]}, {len(results)} episodes"
             + "".join(f", {k} = {v}" for k, v in study.env_kwargs) + ".", "",
             f"## Degradation: mean RMSE at the axis's largest magnitude / nominal mean RMSE ({there})", "",
             "| controller | nominal RMSE | "
             + " | ".join(f"{a} ({' / '.join(f'{m:g}' for m in shown[a])})" for a in columns)
             + f" | points below {anchor} | limit joint-steps, all points |",
             "|---|---|" + "---|" * (len(columns) + 2)]  # fmt: skip
    nominal = deg.groupby("entry")["rmse_nominal"].first()
    for entry in order:
        row = " | ".join(_cell(cells.loc[(entry, a)], study.success_per_magnitude) for a in columns)
        lines.append(f"| {entry} | {nominal[entry]:.4f} | {row} | {below[entry]}/{len(points)} | "
                     f"{hits[entry]} |")  # fmt: skip
    lines += ["", robustness.markdown(data).split("\n", 1)[1]]
    stem = "ood_agents_" + study.robot
    FIGURES.mkdir(parents=True, exist_ok=True)
    (FIGURES / f"{stem}.md").write_text("\n".join(lines) + "\n")
    figure(tables, FIGURES / f"{stem}.png", study)
    shutil.copy(out / "results.csv", FIGURES / f"{stem}_episodes.csv")

    print("\n".join(lines[2 : 8 + len(order)]))
    better = {a: int((wide.loc[a] < wide.loc[anchor]).sum()) for a in study.agents}
    print(f"axes (of {len(robustness.AXES)}) on which each agent degrades less than {anchor}: "
          + ", ".join(f"{a} {n}" for a, n in better.items()))  # fmt: skip


if __name__ == "__main__":
    main()
