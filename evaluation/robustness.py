"""Robustness sweeps: one axis of model error or disturbance at a time, and their per-axis leaderboard.

The ``robustness`` preset (:func:`variants`) runs every controller on ``CartPole-v0``,
``Biped5Step-v2`` and ``Biped5Walk-v0`` at the nominal point and at three magnitudes (latency: two) of
each axis of :data:`AXES`:

===================  ==================================  ==============================================
axis                 magnitude (unit)                    the variant
===================  ==================================  ==============================================
``link_mass``        a (fraction)                        each link's mass and inertia × U(1 − a, 1 + a)
``friction``         f (fraction of the torque limit)    Coulomb friction f·u_max and viscous friction
                                                         f·u_max / (2 rad/s) on every actuated joint
``motor_strength``   g (fraction)                        each motor's strength U(g, 1)
``latency``          control steps                       the torques act that many steps late
``push``             Δv [m/s]                            one push at t = 0.1 s of 0.1 s with the force
                                                         that would change the nominal robot's speed by
                                                         Δv (F = Δv M / 0.1 s, M the nominal model's
                                                         total mass; at mass scale s the speed changes
                                                         by about Δv / s), on the pole or the torso,
                                                         forward or backward (seeded)
``sensor_noise``     σ_q [rad or m]                      measured q with N(0, σ_q²), q̇ with
                                                         N(0, (10 σ_q / s)²)
===================  ==================================  ==============================================

:func:`report` writes ``robustness.md`` (one table per axis and env: success rate and mean RMSE per
controller and magnitude, magnitude 0 being the nominal point) and ``figures/robustness_<axis>.png``
(RMSE and success rate against the magnitude, one line per controller, 95 % bands: the t-interval of
the mean RMSE over the episodes that ran, Wilson's interval of the success rate).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from pdqp_gym import models
from pdqp_gym.evaluation.leaderboard import confidence_interval, entries
from pdqp_gym.evaluation.plots import unique_legend
from pdqp_gym.evaluation.spec import Variant, env_class, short_env

ENVS = ("pdqp_gym/CartPole-v0", "pdqp_gym/Biped5Step-v2", "pdqp_gym/Biped5Walk-v0")
"""The preset's envs: both robots, the cart-pole's regulation and the biped's step and walk."""

AXES: dict[str, tuple[str, tuple[float, ...]]] = {
    "link_mass": ("per-link mass and inertia error a (× U(1−a, 1+a))", (0.1, 0.25, 0.5)),
    "friction": ("joint friction f (Coulomb f·u_max)", (0.01, 0.03, 0.1)),
    "motor_strength": ("weakest motor strength g (U(g, 1))", (0.9, 0.8, 0.7)),
    "latency": ("actuation latency [control steps]", (1, 2)),
    "push": ("push Δv [m/s] (0.1 s at t = 0.1 s)", (0.05, 0.1, 0.2)),
    "sensor_noise": ("measurement noise σ_q [rad, m] (σ_q̇ = 10 σ_q /s)", (0.001, 0.003, 0.01)),
}
"""axis: (label with unit, magnitudes)."""

NOMINAL = {"link_mass": 0.0, "friction": 0.0, "motor_strength": 1.0, "latency": 0, "push": 0.0,
           "sensor_noise": 0.0}  # fmt: skip
"""The magnitude at which each axis is nominal (where the nominal point is drawn)."""

PUSH_TIME, PUSH_DURATION = 0.1, 0.1
"""Start [s] and length [s] of the push of the ``push`` axis."""


def variant(axis: str, magnitude: float, env_id: str) -> Variant:
    """The :class:`Variant` of ``axis`` at ``magnitude`` on ``env_id`` (module docstring)."""
    m = float(magnitude)
    robot = env_class(env_id).robot
    if axis == "link_mass":
        return Variant(axis, m, model_error={"link_mass": [1.0 - m, 1.0 + m]})
    if axis == "friction":
        u_max = float(models.load(robot).u_max.max())
        return Variant(
            axis, m, model_error={"coulomb_friction": m * u_max, "viscous_friction": m * u_max / 2.0}
        )
    if axis == "motor_strength":
        return Variant(axis, m, model_error={"motor_strength": [m, 1.0]})
    if axis == "latency":
        return Variant(axis, m, model_error={"latency": int(magnitude)})
    if axis == "push":
        force = m * models.load(robot).total_mass() / PUSH_DURATION
        push = {"force": round(force, 6), "duration": PUSH_DURATION, "times": [PUSH_TIME]}
        return Variant(axis, m, disturbance={"push": push})
    if axis == "sensor_noise":
        return Variant(axis, m, disturbance={"sensor_noise": {"q_std": m, "qd_std": 10.0 * m}})
    raise ValueError(f"unknown robustness axis {axis!r}; valid: {', '.join(AXES)}")


def variants(envs: tuple[str, ...] = ENVS) -> list[Variant]:
    """The nominal point and every axis's magnitudes, each for the envs it is built for."""
    out = [Variant("nominal", 0.0)]
    for axis, (_, magnitudes) in AXES.items():
        for magnitude in magnitudes:
            for env_id in envs:
                v = variant(axis, magnitude, env_id)
                out.append(Variant(v.axis, v.magnitude, v.model_error, v.disturbance, (env_id,)))
    return out


MODEL_ERRORS: dict[str, dict] = {
    "links25": {"link_mass": [0.75, 1.25]},
    "links50": {"link_mass": [0.5, 1.5]},
    "friction": {"coulomb_friction": [0.0, 0.1], "viscous_friction": [0.0, 0.05]},
    "weak_motors": {"motor_strength": [0.7, 1.0]},
    "late": {"latency": 1},
    "realistic": {"link_mass": [0.8, 1.2], "com_offset": [-0.005, 0.005], "coulomb_friction": [0.0, 0.05],
                  "viscous_friction": [0.0, 0.02], "motor_strength": [0.9, 1.0], "latency": [0, 1]},
}  # fmt: skip
"""Named model errors of ``pdqp-eval --model-error`` (frictions in N·m or N)."""

DISTURBANCES: dict[str, dict] = {
    "push": {"push": {"force": 2.0, "duration": 0.1, "interval": [0.5, 1.5]}},
    "noise": {"sensor_noise": {"q_std": 0.003, "qd_std": 0.03}},
    "action_noise": {"action_noise": {"std": 0.1}},
}
"""Named disturbances of ``pdqp-eval --disturbance`` (forces [N] at the env's ``disturbance_link``)."""


def _named_or_file(value: str, named: dict[str, dict], what: str) -> dict:
    import json

    from pdqp_gym.evaluation.errors import SpecError
    from pdqp_gym.evaluation.spec import read_sweep_file

    if value in named:
        return dict(named[value])
    path = Path(value)
    if path.suffix.lower() == ".json" and path.is_file():
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise SpecError(f"{path}: not valid JSON: {exc}") from None
    elif path.suffix.lower() in (".toml", ".yaml", ".yml", ".json"):
        data = read_sweep_file(path)
    else:
        raise SpecError(f"--{what} {value!r} is neither a name ({', '.join(named)}) nor a .toml, .yaml or "
                        ".json file")  # fmt: skip
    if not isinstance(data, dict):
        raise SpecError(f"{path}: a {what} file holds a table of keys")
    return data


def custom_variant(model_error: str | None, disturbance: str | None) -> Variant:
    """The one variant of ``pdqp-eval --model-error ... --disturbance ...`` (names or files)."""
    return Variant(
        "custom",
        math.nan,
        model_error=_named_or_file(model_error, MODEL_ERRORS, "model-error") if model_error else {},
        disturbance=_named_or_file(disturbance, DISTURBANCES, "disturbance") if disturbance else {},
    )


# ---------------------------------------------------------------------------- the report
def frame(results: pd.DataFrame, configs: dict[str, dict]) -> pd.DataFrame:
    """``results`` with ``entry``, ``axis`` and ``magnitude`` (from each episode's recorded variant);
    rows without a variant are left out."""
    axis, magnitude = [], []
    for eid in results["episode_id"]:
        v = configs.get(eid, {}).get("episode", {}).get("variant") or {}
        axis.append(v.get("axis"))
        magnitude.append(v.get("magnitude", math.nan))
    out = results.assign(entry=entries(results), axis=axis, magnitude=magnitude)
    return out[out["axis"].notna()]


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson's 95 % interval of a success rate (low, high); (nan, nan) for n = 0."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def axis_table(data: pd.DataFrame, axis: str) -> pd.DataFrame:
    """One row per (env, entry, magnitude) of ``axis`` (the nominal point at the axis's nominal
    magnitude): episodes, success rate and its Wilson band, mean RMSE and its t-band."""
    rows = data[data["axis"] == axis]
    nominal = data[data["axis"] == "nominal"].assign(magnitude=NOMINAL.get(axis, 0.0))
    records = []
    for (env, entry, mag), g in pd.concat([nominal, rows]).groupby(["env", "entry", "magnitude"]):
        ok = g[g["status"] == "ok"]
        mean, half, _ = confidence_interval(ok["rmse"])
        low, high = wilson(int(g["success"].sum()), len(g))
        records.append({"env": env, "entry": entry, "magnitude": float(mag), "episodes": len(g),
                        "success_rate": float(g["success"].mean()), "success_low": low, "success_high": high,
                        "rmse_mean": mean, "rmse_ci95": half})  # fmt: skip
    return pd.DataFrame(records)


def _cell(row) -> str:
    rmse = "–" if not math.isfinite(row.rmse_mean) else f"{row.rmse_mean:.3g}"
    return f"{100 * row.success_rate:.0f} % · {rmse}"


def markdown(data: pd.DataFrame) -> str:
    lines = [
        "# Robustness: one axis at a time",
        "",
        "Each cell: success rate · mean RMSE (over the episodes that ran) of the seeds; magnitude 0 (or 1 "
        "for motor strength) is the nominal robot. Figures: `figures/robustness_<axis>.png`.",
        "",
    ]
    for axis, (label, _) in AXES.items():
        table = axis_table(data, axis)
        if table.empty or not (data["axis"] == axis).any():
            continue
        lines += [f"## {axis}: {label}", ""]
        for env, t in table.groupby("env"):
            mags = sorted(t["magnitude"].unique(), reverse=axis == "motor_strength")
            header = "| controller | " + " | ".join(f"{m:g}" for m in mags) + " |"
            lines += [f"### {short_env(env)}", "", header, "|---|" + "---|" * len(mags)]
            for entry, e in t.groupby("entry"):
                cells = {r.magnitude: _cell(r) for r in e.itertuples()}
                lines.append(f"| {entry} | " + " | ".join(cells.get(m, "") for m in mags) + " |")
            lines.append("")
    return "\n".join(lines)


def figure(data: pd.DataFrame, axis: str, path: Path) -> Path:
    """RMSE and success rate against the magnitude of ``axis``: one row of two panels per env."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    table = axis_table(data, axis)
    envs = sorted(table["env"].unique())
    fig, axes = plt.subplots(len(envs), 2, figsize=(11, 3.2 * len(envs)), squeeze=False)
    fig.subplots_adjust(left=0.08, right=0.8, top=0.92, bottom=0.08, hspace=0.45)
    names = sorted(table["entry"].unique())
    cmap = plt.get_cmap("tab10" if len(names) <= 10 else "tab20")
    for row, env in zip(axes, envs, strict=True):
        t = table[table["env"] == env]
        for i, name in enumerate(names):
            e = t[t["entry"] == name].sort_values("magnitude")
            if e.empty:
                continue
            x = e["magnitude"].to_numpy(dtype=float)
            y, half = e["rmse_mean"].to_numpy(dtype=float), e["rmse_ci95"].to_numpy(dtype=float)
            row[0].plot(x, y, marker="o", ms=3, color=cmap(i), label=name)
            half = np.where(np.isfinite(half), half, 0.0)
            row[0].fill_between(x, y - half, y + half, color=cmap(i), alpha=0.15, linewidth=0)
            row[1].plot(x, e["success_rate"], marker="o", ms=3, color=cmap(i))
            row[1].fill_between(
                x, e["success_low"], e["success_high"], color=cmap(i), alpha=0.15, linewidth=0
            )
        row[0].set_title(f"{short_env(env)}: RMSE (mean ± 95 % CI)")
        row[1].set_title(f"{short_env(env)}: success rate (95 % Wilson)")
        row[1].set_ylim(-0.05, 1.05)
        for ax in row:
            ax.set_xlabel(AXES[axis][0])
            ax.grid(True, alpha=0.3)
    handles, labels = unique_legend(axes[:, 0])
    fig.legend(handles, labels, loc="center left", bbox_to_anchor=(0.81, 0.5), title="controller")
    fig.suptitle(f"robustness: {axis}")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def report(results: pd.DataFrame, configs: dict[str, dict], out_dir: str | Path) -> list[Path]:
    """Write ``robustness.md`` and one figure per axis into ``out_dir``; the paths (none without variants)."""
    data = frame(results, configs)
    if data.empty:
        return []
    out = Path(out_dir)
    path = out / "robustness.md"
    path.write_text(markdown(data) + "\n")
    written = [path]
    for axis in AXES:
        if (data["axis"] == axis).any():
            written.append(figure(data, axis, out / "figures" / f"robustness_{axis}.png"))
    return written
