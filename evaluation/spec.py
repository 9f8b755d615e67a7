"""What a sweep is: controllers × envs × mass scales × seeds (× gain sets), and the episodes it expands to.

A :class:`Sweep` is plain data (it can come from a preset, a TOML or YAML file, CLI flags or
Python); :meth:`Sweep.episodes` validates it against the env and controller registries and
expands it into :class:`Episode` records in a fixed order. An episode is identified by
:attr:`Episode.episode_id`, a hash of everything that determines its outcome, which is how a
rerun into the same folder knows what is already done.

Lists and ranges (CLI flags, or strings in a sweep file):

- seeds: ``"0-4"`` (inclusive) and ``"0,3,7"``, mixed freely: ``"0-2,10"``;
- mass scales: ``"1,2,3"`` and ``"1:3:0.5"`` (start:stop:step, stop included): ``"1:3:1,5"``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pdqp_gym.envs import ENV_IDS
from pdqp_gym.evaluation import controllers
from pdqp_gym.evaluation.errors import SpecError, unknown
from pdqp_gym.models import MASS_SCALE_RANGE, check_mass_scale

ALL = "all"
DEFAULT_GAINS = "default"
ENV_KWARGS_ALL = "*"
"""Key of ``env_kwargs`` whose kwargs apply to every env (an env's own key wins)."""

_ENV_ID = re.compile(r"^(?P<ns>[\w.]+/)?(?P<name>[\w.]+)-v(?P<version>\d+)$")


# ---------------------------------------------------------------------------- envs
def env_ids() -> list[str]:
    """Every registered pdqp_gym env id."""
    return sorted(ENV_IDS)


def latest_env_ids() -> list[str]:
    """The newest version of each registered task (``Biped5Step-v1`` supersedes ``-v0``)."""
    best: dict[str, tuple[int, str]] = {}
    for env_id in ENV_IDS:
        m = _ENV_ID.match(env_id)
        name, version = (m["name"], int(m["version"])) if m else (env_id, 0)
        if name not in best or version > best[name][0]:
            best[name] = (version, env_id)
    return sorted(env_id for _, env_id in best.values())


def resolve_env(name: str) -> str:
    """The full env id for ``name`` (``"CartPole-v0"`` or ``"pdqp_gym/CartPole-v0"``)."""
    if name in ENV_IDS:
        return name
    if f"pdqp_gym/{name}" in ENV_IDS:
        return f"pdqp_gym/{name}"
    raise unknown("env", name, env_ids())


def short_env(env_id: str) -> str:
    """``"CartPole-v0"`` for ``"pdqp_gym/CartPole-v0"``."""
    return env_id.split("/", 1)[-1]


def env_class(env_id: str) -> type:
    """The env class of an env id, without making the env."""
    module, cls = ENV_IDS[env_id].split(":")
    return getattr(importlib.import_module(module), cls)


def robot_of(env_id: str) -> str:
    """The robot of an env id (its class's ``robot``), without making the env."""
    return env_class(env_id).robot


# ---------------------------------------------------------------------------- lists and ranges
def _items(value: Any, what: str) -> list[str]:
    if isinstance(value, str):
        parts = [p.strip() for p in value.split(",")]
        if any(not p for p in parts):
            raise SpecError(f"{what}: empty item in {value!r}")
        return parts
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [str(value)]
    if isinstance(value, Iterable):
        out: list[str] = []
        for v in value:
            out += _items(v, what)
        return out
    raise SpecError(f"{what} must be a list or a string such as '0-4' or '1,2,3', got {value!r}")


def parse_seeds(value: Any) -> list[int]:
    """Seeds from ``"0-4"``, ``"0,3,7"``, ``[0, 1]`` or a mix; each ≥ 0, duplicates dropped, order kept."""
    seeds: list[int] = []
    for item in _items(value, "seeds"):
        m = re.fullmatch(r"(\d+)\s*-\s*(\d+)", item)
        try:
            part = list(range(int(m[1]), int(m[2]) + 1)) if m else [int(item)]
        except ValueError:
            raise SpecError(f"seeds: {item!r} is neither an integer nor a range such as 0-4") from None
        if m and int(m[1]) > int(m[2]):
            raise SpecError(f"seeds: range {item!r} is empty (write low-high)")
        if any(s < 0 for s in part):
            raise SpecError(f"seeds must be >= 0, got {item!r}")
        seeds += [s for s in part if s not in seeds]
    if not seeds:
        raise SpecError("seeds: no seed given")
    return seeds


def parse_mass_scales(value: Any) -> list[float]:
    """Mass scales from ``"1,2,3"``, ``"1:3:0.5"`` (stop included), ``[1, 2]`` or a mix; each in
    :data:`pdqp_gym.models.MASS_SCALE_RANGE`."""
    scales: list[float] = []
    for item in _items(value, "mass scales"):
        try:
            if ":" in item:
                start, stop, step = (float(v) for v in item.split(":"))
                if not step > 0 or stop < start:
                    raise SpecError(f"mass scales: range {item!r} needs start <= stop and step > 0")
                count = int(math.floor((stop - start) / step + 1e-9)) + 1
                part = [round(start + k * step, 12) for k in range(count)]
            else:
                part = [float(item)]
        except ValueError:
            raise SpecError(
                f"mass scales: {item!r} is neither a number nor a range such as 1:3:0.5"
            ) from None
        for s in part:
            try:
                check_mass_scale(s)
            except ValueError:
                low, high = MASS_SCALE_RANGE
                raise SpecError(f"mass scales must lie in [{low:g}, {high:g}], got {item!r}") from None
            if s not in scales:
                scales.append(s)
    if not scales:
        raise SpecError("mass scales: none given")
    return scales


def parse_names(value: Any, what: str) -> list[str] | None:
    """A list of names from ``"a,b"`` or a list; ``None`` for ``"all"`` (every available one)."""
    if value is None:
        return None
    names = _items(value, what)
    if names == [ALL]:
        return None
    if ALL in names:
        raise SpecError(f"{what}: 'all' cannot be mixed with names")
    return list(dict.fromkeys(names))


# ---------------------------------------------------------------------------- episodes
def _canonical(value: Any) -> Any:
    """JSON-able, order-independent form (for hashing and for files)."""
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value)
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return _canonical(value.tolist())
    raise SpecError(f"sweep values must be numbers, strings, booleans, lists or tables, got {value!r}")


@dataclass(frozen=True)
class Episode:
    """One closed-loop episode: a controller spec on an env at a mass scale and seed.

    Attributes:
        controller: a controller spec (``pdqp_gym.evaluation.controllers``).
        env: full env id.
        mass_scale: true-inertia multiplier of the simulation (the controller keeps the nominal model).
        seed: ``env.reset(seed=seed)``; it alone draws the initial state.
        gains: gain-set name (``"default"``: the controller's documented defaults).
        overrides: controller parameters that the gain set replaces.
        env_kwargs: further ``gym.make`` kwargs (``mass_scale`` excluded).
        variant: the model error and disturbances of a robustness sweep (:class:`Variant`'s
            ``to_dict``; empty: none). Left out of ``to_dict`` when empty, so that the ids of sweeps
            without variants do not change.
    """

    controller: str
    env: str
    mass_scale: float
    seed: int
    gains: str = DEFAULT_GAINS
    overrides: Mapping[str, Any] = field(default_factory=dict)
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    variant: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = _canonical(dataclasses.asdict(self))
        if not out["variant"]:
            del out["variant"]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Episode:
        return cls(**{f.name: data[f.name] for f in dataclasses.fields(cls) if f.name in data})

    @property
    def episode_id(self) -> str:
        """16 hex digits of SHA-256 over the canonical JSON of every field."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def entry(self) -> str:
        """The leaderboard's name for the controller: ``mf_pdqp`` or ``mf_pdqp[high]``."""
        return self.controller if self.gains == DEFAULT_GAINS else f"{self.controller}[{self.gains}]"


# ---------------------------------------------------------------------------- variants
VARIANT_KEYS = ("axis", "magnitude", "model_error", "disturbance", "envs")


@dataclass(frozen=True)
class Variant:
    """One point of a robustness sweep: a model error and disturbances at a magnitude of an axis.

    Attributes:
        axis: the axis's name (``"link_mass"``, ``"push"``, ...; ``"nominal"`` for the nominal point,
            which every axis's table and figure show at magnitude 0).
        magnitude: where on the axis, in the axis's unit (``pdqp_gym.evaluation.robustness.AXES``).
        model_error: ``pdqp_gym.model_error.ModelError`` keys (``gym.make(..., model_error=...)``).
        disturbance: ``pdqp_gym.wrappers.disturbances.wrap`` spec.
        envs: the env ids it applies to (None: every env of the sweep).
    """

    axis: str = "custom"
    magnitude: float = math.nan
    model_error: Mapping[str, Any] = field(default_factory=dict)
    disturbance: Mapping[str, Any] = field(default_factory=dict)
    envs: tuple[str, ...] | None = None

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Variant:
        if not isinstance(data, Mapping):
            raise SpecError(f"a variant is a table of {', '.join(VARIANT_KEYS)}, got {data!r}")
        bad = sorted(set(data) - set(VARIANT_KEYS))
        if bad:
            raise SpecError(f"unknown variant key {bad[0]!r}; valid: {', '.join(VARIANT_KEYS)}")
        envs = data.get("envs")
        return cls(
            axis=str(data.get("axis", "custom")),
            magnitude=float(data.get("magnitude", math.nan)),
            model_error=dict(data.get("model_error") or {}),
            disturbance={k: dict(v) for k, v in dict(data.get("disturbance") or {}).items()},
            envs=None if envs is None else tuple(resolve_env(e) for e in _items(envs, "variant envs")),
        )

    def to_dict(self) -> dict[str, Any]:
        """What an episode records (``envs`` is the sweep's business, not the episode's)."""
        return _canonical(
            {"axis": self.axis, "magnitude": self.magnitude, "model_error": dict(self.model_error),
             "disturbance": dict(self.disturbance)}
        )  # fmt: skip


# ---------------------------------------------------------------------------- the sweep
SWEEP_KEYS = (
    "name",
    "preset",
    "controllers",
    "envs",
    "mass_scales",
    "seeds",
    "gains",
    "env_kwargs",
    "variants",
    "seed_limits",
    "figures",
    "out",
    "workers",
    "backend",
    "ray_address",
    "episode_timeout",
)
"""Keys a sweep file may set (``preset`` names the base sweep; the last five are run options)."""


@dataclass
class Sweep:
    """Controllers × envs × mass scales × seeds × gain sets.

    Attributes:
        name: a label for the leaderboard and the default output folder.
        controllers: controller specs, or ``None`` for every controller available for each env's
            robot (registry, then shipped agents, these only on the envs that list them:
            ``pdqp_gym.agents.registry.listed_on``). Named controllers run on the envs whose robot
            they support; a name supported by none of the envs is an error.
        envs: env ids (short names accepted), or ``None`` for the newest version of every task.
        mass_scales: true-inertia multipliers.
        seeds: env seeds.
        gains: ``{set: {controller: {parameter: value}}}``; each controller runs with its defaults
            (set ``"default"``) and with every set that names it.
        env_kwargs: ``{env id or "*": {kwarg: value}}`` passed to ``gym.make``.
        variants: robustness points (:class:`Variant`); each episode runs once per variant that
            applies to its env (none: once, nominal).
        seed_limits: ``{env id: k}``: that env runs only the first k of ``seeds`` (a costly env in a
            quick preset).
        figures: also write the paper's figure analogs (``pdqp_gym.evaluation.figures``).
    """

    name: str = "custom"
    controllers: list[str] | None = None
    envs: list[str] | None = None
    mass_scales: list[float] = field(default_factory=lambda: [1.0, 2.0, 3.0])
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    gains: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    env_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    variants: list[Variant] = field(default_factory=list)
    seed_limits: dict[str, int] = field(default_factory=dict)
    figures: bool = False

    def to_dict(self) -> dict[str, Any]:
        return _canonical(dataclasses.asdict(self))

    def resolved_envs(self) -> list[str]:
        return (
            latest_env_ids() if self.envs is None else list(dict.fromkeys(resolve_env(e) for e in self.envs))
        )

    def env_kwargs_for(self, env_id: str) -> dict[str, Any]:
        kwargs = {**self.env_kwargs.get(ENV_KWARGS_ALL, {})}
        for key, value in self.env_kwargs.items():
            if key != ENV_KWARGS_ALL and resolve_env(key) == env_id:
                kwargs.update(value)
        return kwargs

    def seeds_for(self, env_id: str) -> list[int]:
        """The seeds ``env_id`` runs: ``seeds``, cut to its ``seed_limits`` entry."""
        for key, limit in self.seed_limits.items():
            if resolve_env(key) == env_id:
                return self.seeds[:limit]
        return list(self.seeds)

    def _check(self) -> None:
        if not isinstance(self.name, str) or not re.fullmatch(r"[\w.-]+", self.name):
            raise SpecError(f"sweep name must be letters, digits, '_', '-' or '.', got {self.name!r}")
        self.mass_scales = parse_mass_scales(self.mass_scales)
        self.seeds = parse_seeds(self.seeds)
        for spec in self.controllers or []:
            controllers.validate_name(spec)
        for key, kwargs in self.env_kwargs.items():
            if key != ENV_KWARGS_ALL:
                resolve_env(key)
            if not isinstance(kwargs, Mapping):
                raise SpecError(f"env_kwargs[{key!r}] must be a table of keyword arguments, got {kwargs!r}")
            if "mass_scale" in kwargs:
                raise SpecError("env_kwargs must not set mass_scale; list the scales in mass_scales")
            if "model_error" in kwargs:
                raise SpecError("env_kwargs must not set model_error; use variants (or --model-error)")
        self.variants = [v if isinstance(v, Variant) else Variant.from_dict(v) for v in self.variants]
        for v in self.variants:
            _check_variant(v)
        for key, limit in self.seed_limits.items():
            resolve_env(key)
            if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
                raise SpecError(f"seed_limits[{key!r}] must be an integer >= 1, got {limit!r}")
        for set_name, per_controller in self.gains.items():
            if not re.fullmatch(r"[\w.-]+", set_name) or set_name == DEFAULT_GAINS:
                raise SpecError(f"gain set name {set_name!r} must be a word other than 'default'")
            if not isinstance(per_controller, Mapping):
                raise SpecError(f"gains.{set_name} must map controller names to parameter tables")
            for spec, params in per_controller.items():
                controllers.validate_name(spec)
                if not isinstance(params, Mapping) or not params:
                    raise SpecError(f"gains.{set_name}.{spec} must be a non-empty table of parameters")

    def plan(self) -> tuple[list[Episode], list[str]]:
        """``(episodes, notes)``: the validated episodes in a fixed order, and what was skipped and why."""
        self._check()
        envs = self.resolved_envs()
        robots = {env_id: robot_of(env_id) for env_id in envs}
        notes: list[str] = []
        if self.controllers is not None:
            for spec in self.controllers:
                if not any(controllers.supports(spec, r) for r in robots.values()):
                    raise SpecError(
                        f"controller {spec!r} is not available for any selected env "
                        f"({', '.join(f'{short_env(e)}: {r}' for e, r in robots.items())}); "
                        + "; ".join(
                            f"for {r}: {', '.join(controllers.available(r)) or '(none)'}"
                            for r in sorted(set(robots.values()))
                        )
                    )
        episodes: list[Episode] = []
        for env_id in envs:
            robot = robots[env_id]
            specs = controllers.available(robot, env_id) if self.controllers is None else self.controllers
            kwargs = self.env_kwargs_for(env_id)
            for spec in specs:
                if not controllers.supports(spec, robot):
                    notes.append(f"{spec} skipped on {short_env(env_id)}: not implemented for {robot}")
                    continue
                sets = [(DEFAULT_GAINS, {})] + [
                    (s, dict(per[spec])) for s, per in self.gains.items() if spec in per
                ]
                variants = [v.to_dict() for v in self.variants if v.envs is None or env_id in v.envs]
                for set_name, overrides in sets:
                    for variant in variants or [{}]:
                        for mass in self.mass_scales:
                            for seed in self.seeds_for(env_id):
                                episodes.append(
                                    Episode(
                                        spec,
                                        env_id,
                                        float(mass),
                                        int(seed),
                                        set_name,
                                        _canonical(overrides),
                                        _canonical(kwargs),
                                        variant,
                                    )
                                )
            if not specs:
                notes.append(f"{short_env(env_id)}: no controller available for {robot} yet")
        if not episodes:
            raise SpecError("the sweep has no episode: " + ("; ".join(notes) or "nothing selected"))
        return episodes, notes

    def episodes(self) -> list[Episode]:
        return self.plan()[0]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], base: Sweep | None = None) -> Sweep:
        """A sweep from a mapping (a parsed sweep file); run options (out, workers, ...) are ignored here."""
        bad = sorted(set(data) - set(SWEEP_KEYS))
        if bad:
            raise SpecError(f"unknown sweep key {bad[0]!r}; valid: {', '.join(SWEEP_KEYS)}", list(SWEEP_KEYS))
        if base is None:
            from pdqp_gym.evaluation.presets import preset

            base = preset(data["preset"]) if "preset" in data else cls()
        sweep = dataclasses.replace(base)
        if "name" in data:
            sweep.name = str(data["name"])
        if "controllers" in data:
            sweep.controllers = parse_names(data["controllers"], "controllers")
        if "envs" in data:
            sweep.envs = parse_names(data["envs"], "envs")
        if "mass_scales" in data:
            sweep.mass_scales = parse_mass_scales(data["mass_scales"])
        if "seeds" in data:
            sweep.seeds = parse_seeds(data["seeds"])
            sweep.seed_limits = {}  # the file's seeds, on every env (unless it sets seed_limits itself)
        if "gains" in data:
            sweep.gains = {k: {c: dict(p) for c, p in v.items()} for k, v in dict(data["gains"]).items()}
        if "env_kwargs" in data:
            sweep.env_kwargs = {k: dict(v) for k, v in dict(data["env_kwargs"]).items()}
        if "variants" in data:
            sweep.variants = [Variant.from_dict(v) for v in data["variants"]]
        if "seed_limits" in data:
            sweep.seed_limits = dict(data["seed_limits"])
        if "figures" in data:
            sweep.figures = bool(data["figures"])
        return sweep


def _check_variant(variant: Variant) -> None:
    """A one-line ``SpecError`` for a variant whose model error or disturbance spec is wrong."""
    from pdqp_gym.model_error import ModelError
    from pdqp_gym.wrappers.disturbances import WRAPPERS

    try:
        ModelError.coerce(dict(variant.model_error))
    except ValueError as exc:
        raise SpecError(f"variant {variant.axis}: {exc}") from None
    for key, args in variant.disturbance.items():
        if key not in WRAPPERS:
            raise SpecError(
                f"variant {variant.axis}: unknown disturbance {key!r}; valid: {', '.join(WRAPPERS)}"
            )
        if not isinstance(args, Mapping):
            raise SpecError(f"variant {variant.axis}: disturbance {key!r} must be a table of arguments")


def read_sweep_file(path: str | Path) -> dict[str, Any]:
    """The mapping in a ``.toml`` (tomllib) or ``.yaml``/``.yml`` (PyYAML) sweep file."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"sweep file {str(path)!r} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".toml":
        try:
            import tomllib
        except ImportError:  # Python 3.10
            try:
                import tomli as tomllib  # type: ignore[no-redef]
            except ImportError:
                raise SpecError("reading TOML on Python 3.10 needs tomli: pip install tomli") from None
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise SpecError(f"{path}: not valid TOML: {exc}") from None
    elif suffix in (".yaml", ".yml"):
        try:
            import yaml
        except ImportError:
            raise SpecError("reading YAML sweep files needs PyYAML: pip install pyyaml") from None
        try:
            data = yaml.safe_load(path.read_text())
        except yaml.YAMLError as exc:
            raise SpecError(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
    else:
        raise SpecError(f"sweep file {str(path)!r} must end in .toml, .yaml or .yml")
    if not isinstance(data, dict):
        raise SpecError(f"{path}: a sweep file holds a table of keys, got {type(data).__name__}")
    return data
