"""Scenario files (TOML): loading, variants, overrides and validation.

A scenario is read into a raw dict, variant parameters sampled by seed and ``--set`` overrides are
applied to that dict by dotted path, and only then is it validated into frozen dataclasses. Every
error names the file, the field and the fix. The format is documented in ``scenarios/README.md``.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coop_sim.nets import NETWORKS, NetworkInfo
from coop_sim.perception import SensorConfig
from coop_sim.prediction import PredictionConfig
from coop_sim.virtual_driver import DriverSpec

SCENARIOS_DIR = Path(__file__).resolve().parent.parent / "scenarios"

#: Vehicle dimensions (length, width) in metres; must match ``sumo_nets/vtypes.add.xml`` (tested).
VTYPE_DIMENSIONS_M: dict[str, tuple[float, float]] = {
    "ego": (4.8, 1.9),
    "car": (4.5, 1.8),
    "sports_car": (4.4, 1.9),
    "truck": (16.5, 2.55),
    "van": (5.5, 2.0),
}
ACTOR_TYPES = ("car", "sports_car", "truck", "van")
ACTIONS = ("change_left", "change_right")
#: Trigger kind -> its threshold parameter (the trigger fires when the measure is at or below it).
TRIGGER_THRESHOLDS: dict[str, str] = {
    "time": "at_s",
    "gap_to_ego": "max_gap_m",
    "ttc_to_leader": "max_ttc_s",
    "distance_to_leader": "max_gap_m",
    "distance_to_lane_end": "max_distance_m",
}
MODES = ("reactive", "automated", "cooperative")


class ScenarioError(ValueError):
    """A scenario file or override is malformed or inconsistent; the message says how to fix it."""


# --------------------------------------------------------------------------- resolved scenario


@dataclass(frozen=True, slots=True, kw_only=True)
class EgoSpec:
    lane: int
    s_m: float
    """Centre position along the corridor."""
    speed_mps: float
    desired_speed_mps: float


@dataclass(frozen=True, slots=True, kw_only=True)
class ActorSpec:
    actor_id: str
    vtype: str
    lane: int
    rel_s_m: float
    """Centre position relative to the centre of ``rel_to`` (positive: ahead)."""
    rel_to: str
    """"ego" or the id of an actor defined before this one."""
    s_m: float
    """Resolved centre position along the corridor."""
    speed_mps: float
    desired_speed_mps: float
    lane_changes: bool
    """Whether SUMO's lane-change model may move the actor (off by default: the script decides)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Trigger:
    kind: str
    threshold: float
    """Value of the kind's threshold parameter (see ``TRIGGER_THRESHOLDS``)."""
    not_before_s: float


@dataclass(frozen=True, slots=True, kw_only=True)
class ManoeuvreSpec:
    index: int
    actor_id: str
    action: str
    trigger: Trigger
    desired_speed_mps: float | None
    """New desired speed from the trigger on (None: unchanged)."""
    cut_in: bool
    """A cut-in towards the ego's lane: marked by ``cut_in_start`` / ``cut_in_end`` events."""

    @property
    def direction(self) -> int:
        """+1 for a change to the left, -1 to the right."""
        return 1 if self.action == "change_left" else -1


@dataclass(frozen=True, slots=True, kw_only=True)
class BackgroundSpec:
    density_veh_per_km_lane: float
    inflow_veh_per_h: float
    speed_range_mps: tuple[float, float]
    truck_share: float
    clearance_m: float
    """Keep-out distance around the ego and the actors when placing vehicles at t = 0."""


@dataclass(frozen=True, slots=True, kw_only=True)
class InjectionSpec:
    """A scripted driver input: at ``at_s`` the driver says ``vehicle`` will change lanes."""

    vehicle: str
    at_s: float
    direction: int | None
    """+1 left, -1 right; None: from the vehicle's side of the ego at that time."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Scenario:
    name: str
    description: str
    source: str
    """Path of the scenario file."""
    network: NetworkInfo
    duration_s: float
    step_length_s: float
    controller_period_s: float
    seed: int
    variant: int
    """0: the nominal scenario; k >= 1: the parameters of ``[variants]`` sampled with seed k."""
    world_range_m: float
    ego: EgoSpec
    actors: tuple[ActorSpec, ...]
    manoeuvres: tuple[ManoeuvreSpec, ...]
    background: BackgroundSpec | None
    sensor: SensorConfig
    prediction: PredictionConfig
    injections: tuple[InjectionSpec, ...]
    driver: DriverSpec | None
    """The virtual driver of cooperative runs (``[driver]``), if any."""
    variant_values: dict[str, Any]
    resolved: dict[str, Any]
    """The raw scenario after variants and overrides (what was run), JSON-serialisable."""
    file_sha256: str

    @property
    def steps(self) -> int:
        return round(self.duration_s / self.step_length_s)

    @property
    def controller_every_steps(self) -> int:
        return round(self.controller_period_s / self.step_length_s)

    def actor(self, actor_id: str) -> ActorSpec:
        for a in self.actors:
            if a.actor_id == actor_id:
                return a
        raise KeyError(actor_id)


# --------------------------------------------------------------------------- reading helpers


class _Table:
    """Typed access to one TOML table; collects the keys used so unknown ones can be reported."""

    def __init__(self, data: Any, path: str, origin: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{origin}: {path or 'the file'} must be a table, got {type(data).__name__} {data!r}")
        self.data = data
        self.path = path
        self.origin = origin
        self.used: set[str] = set()

    def where(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def fail(self, key: str, problem: str, fix: str) -> ScenarioError:
        return ScenarioError(f"{self.origin}: {self.where(key)}: {problem}; {fix}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.fail(key, "missing", f"add `{key} = ...` to the [{self.path or 'top level'}] table")
            return default
        return self.data[key]

    def number(self, key: str, default: Any = ..., *, lo: float | None = None, hi: float | None = None, unit: str = "") -> Any:
        """A finite float in [lo, hi] (or the default, which may be None)."""
        value = self.raw(key, default)
        if value is None:
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(key, f"expected a number{' in ' + unit if unit else ''}, got {value!r}", "write a plain number")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value}", "write a finite number")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.fail(key, f"{value:g}{unit} is out of range", f"use a value in [{lo:g}, {hi:g}]{unit}")
        return value

    def integer(self, key: str, default: Any = ..., *, lo: int | None = None, hi: int | None = None) -> int:
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {value!r}", "write a whole number without a decimal point")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise self.fail(key, f"{value} is out of range", f"use a value in [{lo}, {hi}]")
        return value

    def string(self, key: str, default: Any = ..., *, choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.fail(key, f"expected a string, got {value!r}", 'write it in quotes, e.g. "..."')
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, choices, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            raise self.fail(key, f"unknown value {value!r}", f"{hint}use one of {', '.join(choices)}")
        return value

    def boolean(self, key: str, default: Any = ...) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {value!r}", "write true or false")
        return value

    def table(self, key: str, default: Any = ...) -> _Table | None:
        value = self.raw(key, default)
        if value is None:
            return None
        return _Table(value, self.where(key), self.origin)

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            key = unknown[0]
            close = difflib.get_close_matches(key, sorted(self.used), n=1)
            hint = f"did you mean `{close[0]}`?" if close else f"known keys: {', '.join(sorted(self.used))}"
            raise self.fail(key, "unknown key", hint)


# --------------------------------------------------------------------------- paths and variants


def _split(path: str) -> list[str]:
    parts = path.split(".")
    if not path or any(not p for p in parts):
        raise ScenarioError(f"bad parameter path {path!r}: use dotted keys such as ego.speed_mps or actors.car.rel_s_m")
    return parts


def _walk(raw: dict[str, Any], parts: list[str], path: str, origin: str) -> tuple[Any, str | int]:
    """The container holding the last key of ``parts`` and that key (lists indexed by id or number)."""
    node: Any = raw
    for i, part in enumerate(parts[:-1]):
        node = _child(node, part, ".".join(parts[: i + 1]), path, origin)
    last = parts[-1]
    if isinstance(node, list):
        return node, _list_index(node, last, path, origin)
    if not isinstance(node, dict):
        raise ScenarioError(f"{origin}: {path}: {'.'.join(parts[:-1])} is not a table")
    return node, last


def _list_index(node: list[Any], part: str, path: str, origin: str) -> int:
    if part.isdigit() and int(part) < len(node):
        return int(part)
    for i, item in enumerate(node):
        if isinstance(item, dict) and item.get("id") == part:
            return i
    ids = [str(item.get("id", i)) if isinstance(item, dict) else str(i) for i, item in enumerate(node)]
    raise ScenarioError(f"{origin}: {path}: no entry {part!r}; use an index 0..{len(node) - 1} or an id ({', '.join(ids)})")


def _child(node: Any, part: str, so_far: str, path: str, origin: str) -> Any:
    if isinstance(node, list):
        return node[_list_index(node, part, path, origin)]
    if isinstance(node, dict):
        # a missing table is created; validation then reports any key that does not belong there
        return node.setdefault(part, {})
    raise ScenarioError(f"{origin}: {path}: {so_far} is not a table; check the path")


def set_path(raw: dict[str, Any], path: str, value: Any, origin: str) -> None:
    """Set a dotted path (``actors.car.speed_mps``, ``manoeuvres.0.trigger.max_ttc_s``)."""
    container, key = _walk(raw, _split(path), path, origin)
    container[key] = value  # type: ignore[index]


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with a TOML value (``ego.speed_mps=25``, ``name="x"``, ``background.speed_range_mps=[20,30]``)."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected key=value, e.g. --set ego.speed_mps=25")
    key, value_text = (part.strip() for part in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {value_text}")["v"]
    except tomllib.TOMLDecodeError:
        value = value_text  # a bare word is taken as a string
    return key, value


def sample_variant(raw: dict[str, Any], variant: int, origin: str) -> dict[str, Any]:
    """Sample the ``[variants]`` ranges with seed ``variant`` (0: nominal); returns path -> value.

    A range ``[lo, hi]`` of numbers is sampled uniformly (integers if both ends are integers);
    ``{ choices = [...] }`` picks one entry. A key of several paths joined by ``+`` sets all of them
    to the one sampled value (e.g. a vehicle's speed and desired speed).
    """
    spec = raw.get("variants", {})
    if not isinstance(spec, dict):
        raise ScenarioError(f"{origin}: variants: must be a table of path = [lo, hi]")
    if variant == 0 or not spec:
        return {}
    rng = np.random.default_rng([variant, 0xC0])
    out: dict[str, Any] = {}
    for path in sorted(spec):
        rule = spec[path]
        if isinstance(rule, dict) and set(rule) == {"choices"} and isinstance(rule["choices"], list) and rule["choices"]:
            out[path] = rule["choices"][int(rng.integers(len(rule["choices"])))]
        elif (
            isinstance(rule, list)
            and len(rule) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in rule)
            and rule[0] <= rule[1]
        ):
            lo, hi = rule
            if isinstance(lo, int) and isinstance(hi, int):
                out[path] = int(rng.integers(lo, hi + 1))
            else:
                out[path] = float(rng.uniform(lo, hi))
        else:
            raise ScenarioError(f"{origin}: variants.{path}: expected [lo, hi] with lo <= hi or {{ choices = [...] }}, got {rule!r}")
    return {single: value for joined, value in out.items() for single in joined.split("+")}


# --------------------------------------------------------------------------- loading


def resolve_path(name_or_path: str | Path) -> Path:
    """A scenario file path, or the name of one in ``scenarios/``."""
    path = Path(name_or_path)
    if path.exists():
        return path
    named = SCENARIOS_DIR / f"{name_or_path}.toml"
    if named.exists():
        return named
    known = sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml"))
    raise ScenarioError(f"scenario {str(name_or_path)!r} not found: give a path to a .toml file or one of {', '.join(known)}")


def load(
    name_or_path: str | Path,
    *,
    seed: int | None = None,
    overrides: list[str] | tuple[str, ...] = (),
) -> Scenario:
    """Load, vary, override and validate a scenario.

    ``seed`` (None: the file's ``seed``) seeds SUMO and the background traffic and selects the
    variant: seed 0 is the nominal scenario, seed k >= 1 samples ``[variants]`` with k.
    """
    path = resolve_path(name_or_path)
    text = path.read_bytes()
    origin = str(path)
    try:
        raw = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{origin}: not valid TOML: {exc}; fix the syntax at the position given") from exc
    return from_dict(raw, origin=origin, seed=seed, overrides=overrides, file_sha256=hashlib.sha256(text).hexdigest())


def from_dict(
    raw_in: dict[str, Any],
    *,
    origin: str = "<scenario>",
    seed: int | None = None,
    overrides: list[str] | tuple[str, ...] = (),
    file_sha256: str = "",
) -> Scenario:
    raw = copy.deepcopy(raw_in)
    top = _Table(raw, "", origin)
    file_seed = top.integer("seed", 0, lo=0, hi=2**31 - 1)
    run_seed = file_seed if seed is None else seed
    if run_seed < 0:
        raise ScenarioError(f"{origin}: seed {run_seed} is negative; use 0 (nominal) or a positive seed")
    variant_values = sample_variant(raw, run_seed, origin)
    for vpath, value in variant_values.items():
        set_path(raw, vpath, value, f"{origin} (variants.{vpath})")
    for text in overrides:
        key, value = parse_override(text)
        set_path(raw, key, value, f"{origin} (--set {key})")
    raw["seed"] = run_seed
    return _validate(raw, origin, run_seed, variant_values, file_sha256)


def _validate(raw: dict[str, Any], origin: str, seed: int, variant_values: dict[str, Any], sha: str) -> Scenario:
    top = _Table(raw, "", origin)
    name = top.string("name")
    description = top.string("description", "")
    net_name = top.string("network", choices=tuple(NETWORKS))
    net = NETWORKS[net_name]
    step = top.number("step_length_s", 0.1, lo=0.01, hi=0.5, unit=" s")
    period = top.number("controller_period_s", 0.1, lo=0.01, hi=1.0, unit=" s")
    ratio = period / step
    if abs(ratio - round(ratio)) > 1e-9:
        raise top.fail(
            "controller_period_s",
            f"must be a multiple of the sim step (got {period:g} s, step {step:g} s)",
            f"use e.g. {round(max(1, round(ratio)) * step, 6):g} s",
        )
    duration = top.number("duration_s", lo=step, hi=3600.0, unit=" s")
    top.integer("seed", 0)
    world_range = top.number("world_range_m", 300.0, lo=50.0, hi=2000.0, unit=" m")

    ego_t = top.table("ego")
    assert ego_t is not None
    ego = EgoSpec(
        lane=_lane(ego_t, "lane", net, allow_ramp=False),
        s_m=ego_t.number("s_m", lo=20.0, hi=net.length_m - 100.0, unit=" m"),
        speed_mps=ego_t.number("speed_mps", lo=0.0, hi=60.0, unit=" m/s"),
        desired_speed_mps=ego_t.number("desired_speed_mps", lo=1.0, hi=60.0, unit=" m/s"),
    )
    ego_t.done()
    _check_speed(ego_t, ego.speed_mps, ego.desired_speed_mps)

    actors = _actors(top, net, ego, origin)
    manoeuvres = _manoeuvres(top, net, actors, origin)
    bg_t = top.table("background", None)
    background = None
    if bg_t is not None:
        speeds = bg_t.raw("speed_range_mps", [24.0, 34.0])
        if not (
            isinstance(speeds, list)
            and len(speeds) == 2
            and all(isinstance(v, int | float) for v in speeds)
            and 0 < speeds[0] <= speeds[1] <= 60
        ):
            raise bg_t.fail(
                "speed_range_mps", f"expected [lo, hi] in m/s with 0 < lo <= hi <= 60, got {speeds!r}", "write e.g. [24.0, 34.0]"
            )
        background = BackgroundSpec(
            density_veh_per_km_lane=bg_t.number("density_veh_per_km_lane", 6.0, lo=0.0, hi=60.0),
            inflow_veh_per_h=bg_t.number("inflow_veh_per_h", 0.0, lo=0.0, hi=7200.0),
            speed_range_mps=(float(speeds[0]), float(speeds[1])),
            truck_share=bg_t.number("truck_share", 0.15, lo=0.0, hi=1.0),
            clearance_m=bg_t.number("clearance_m", 40.0, lo=0.0, hi=500.0, unit=" m"),
        )
        bg_t.done()
    sensor = _config_table(top, "sensor", SensorConfig)
    prediction = _config_table(top, "prediction", PredictionConfig)
    injections = _injections(top, actors, origin)
    driver = None
    if top.has("driver"):
        driver = _config_table(top, "driver", DriverSpec)
        if driver.target not in {a.actor_id for a in actors}:
            raise ScenarioError(f"{origin}: driver.target: no actor {driver.target!r}; use one of {', '.join(a.actor_id for a in actors)}")
    top.raw("variants", {})
    top.done()
    return Scenario(
        name=name,
        description=description,
        source=origin,
        network=net,
        duration_s=duration,
        step_length_s=step,
        controller_period_s=period,
        seed=seed,
        variant=seed,
        world_range_m=world_range,
        ego=ego,
        actors=actors,
        manoeuvres=manoeuvres,
        background=background,
        sensor=sensor,
        prediction=prediction,
        injections=injections,
        driver=driver,
        variant_values=variant_values,
        resolved=json.loads(json.dumps(raw)),
        file_sha256=sha,
    )


def _config_table(top: _Table, key: str, cls: type) -> Any:
    """A table whose keys are the fields of a frozen config dataclass (defaults for missing keys)."""
    t = top.table(key, {})
    assert t is not None
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if not t.has(name):
            t.used.add(name)
            if f.default is dataclasses.MISSING:
                raise t.fail(name, "missing", f"add `{name} = ...` to the [{key}] table")
            continue
        default = f.default
        if f.type in ("str", str):
            values[name] = t.string(name)
        elif isinstance(default, bool):
            values[name] = t.boolean(name)
        elif isinstance(default, int):
            values[name] = t.integer(name)
        else:
            values[name] = t.number(name)
    t.done()
    try:
        return cls(**values)
    except ValueError as exc:
        raise ScenarioError(f"{top.origin}: {exc}; fix the [{key}] table") from exc


def _injections(top: _Table, actors: tuple[ActorSpec, ...], origin: str) -> tuple[InjectionSpec, ...]:
    raw_list = top.raw("injections", [])
    if not isinstance(raw_list, list):
        raise top.fail("injections", "must be an array of tables", "write each as [[injections]]")
    ids = {a.actor_id for a in actors}
    out = []
    for i, item in enumerate(raw_list):
        t = _Table(item, f"injections[{i}]", origin)
        vehicle = t.string("vehicle")
        if vehicle not in ids:
            raise t.fail("vehicle", f"no actor {vehicle!r}", f"use one of {', '.join(sorted(ids)) or '(no actors defined)'}")
        direction = t.string("direction", "auto", choices=("auto", "left", "right"))
        out.append(
            InjectionSpec(
                vehicle=vehicle,
                at_s=t.number("at_s", lo=0.0, hi=3600.0, unit=" s"),
                direction={"auto": None, "left": 1, "right": -1}[direction],
            )
        )
        t.done()
    return tuple(out)


def _check_speed(t: _Table, speed_mps: float, desired_speed_mps: float) -> None:
    if speed_mps > desired_speed_mps + 1e-9:
        raise t.fail(
            "speed_mps",
            f"{speed_mps:g} m/s is above desired_speed_mps {desired_speed_mps:g} m/s (SUMO cannot insert a vehicle faster than it wants to go)",
            "lower speed_mps or raise desired_speed_mps (in [variants], link both with '+')",
        )


def _lane(t: _Table, key: str, net: NetworkInfo, *, allow_ramp: bool) -> int:
    lo = -1 if (allow_ramp and net.has_ramp) else 0
    lane = t.integer(key)
    if not lo <= lane < net.main_lanes:
        ramp = " (-1 is the acceleration lane)" if lo == -1 else ""
        raise t.fail(key, f"network {net.name} has no lane {lane}", f"use a lane in {lo}..{net.main_lanes - 1}{ramp}")
    return lane


def _actors(top: _Table, net: NetworkInfo, ego: EgoSpec, origin: str) -> tuple[ActorSpec, ...]:
    raw_list = top.raw("actors", [])
    if not isinstance(raw_list, list):
        raise top.fail("actors", "must be an array of tables", "write each actor as [[actors]]")
    out: list[ActorSpec] = []
    for i, item in enumerate(raw_list):
        t = _Table(item, f"actors[{i}]", origin)
        actor_id = t.string("id")
        if not actor_id.isidentifier() or actor_id == "ego":
            raise t.fail("id", f"{actor_id!r} is not a usable id", "use letters, digits and _ (not 'ego')")
        if any(a.actor_id == actor_id for a in out):
            raise t.fail("id", f"duplicate actor id {actor_id!r}", "give every actor its own id")
        rel_to = t.string("rel_to", "ego")
        anchors = {"ego": ego.s_m, **{a.actor_id: a.s_m for a in out}}
        if rel_to not in anchors:
            raise t.fail("rel_to", f"{rel_to!r} is not the ego or an actor defined above", f"use one of {', '.join(anchors)}")
        rel_s_m = t.number("rel_s_m", lo=-500.0, hi=500.0, unit=" m")
        spec = ActorSpec(
            actor_id=actor_id,
            vtype=t.string("type", choices=ACTOR_TYPES),
            lane=_lane(t, "lane", net, allow_ramp=True),
            rel_s_m=rel_s_m,
            rel_to=rel_to,
            s_m=anchors[rel_to] + rel_s_m,
            speed_mps=t.number("speed_mps", lo=0.0, hi=60.0, unit=" m/s"),
            desired_speed_mps=t.number("desired_speed_mps", lo=1.0, hi=60.0, unit=" m/s"),
            lane_changes=t.boolean("lane_changes", False),
        )
        _check_speed(t, spec.speed_mps, spec.desired_speed_mps)
        s_m = spec.s_m
        if not 10.0 <= s_m <= net.length_m - 10.0:
            raise t.fail("rel_s_m", f"puts the actor at s = {s_m:.0f} m, off the {net.length_m:.0f} m corridor", "move it or the ego")
        if spec.lane == -1:
            assert net.accel_lane_s_m is not None
            a0, a1 = net.accel_lane_s_m
            half = VTYPE_DIMENSIONS_M[spec.vtype][0] / 2
            if not a0 + half <= s_m <= a1 - half:
                raise t.fail(
                    "rel_s_m",
                    f"puts the actor at s = {s_m:.0f} m, outside the acceleration lane ({a0:.0f}..{a1:.0f} m)",
                    "place it on the acceleration lane",
                )
        t.done()
        out.append(spec)
    placed = [("ego", "ego", ego.lane, ego.s_m)] + [(a.actor_id, a.vtype, a.lane, a.s_m) for a in out]
    for i, (id_a, type_a, lane_a, s_a) in enumerate(placed):
        for id_b, type_b, lane_b, s_b in placed[i + 1 :]:
            need = 0.5 * (VTYPE_DIMENSIONS_M[type_a][0] + VTYPE_DIMENSIONS_M[type_b][0]) + 2.0
            if lane_a == lane_b and abs(s_a - s_b) < need:
                raise ScenarioError(
                    f"{origin}: actors: {id_a!r} and {id_b!r} overlap on lane {lane_a} "
                    f"(centres {abs(s_a - s_b):.1f} m apart, need >= {need:.1f} m); change rel_s_m of one of them"
                )
    return tuple(out)


def _manoeuvres(top: _Table, net: NetworkInfo, actors: tuple[ActorSpec, ...], origin: str) -> tuple[ManoeuvreSpec, ...]:
    raw_list = top.raw("manoeuvres", [])
    if not isinstance(raw_list, list):
        raise top.fail("manoeuvres", "must be an array of tables", "write each as [[manoeuvres]]")
    by_id = {a.actor_id: a for a in actors}
    out = []
    for i, item in enumerate(raw_list):
        t = _Table(item, f"manoeuvres[{i}]", origin)
        actor_id = t.string("actor")
        if actor_id not in by_id:
            raise t.fail("actor", f"no actor {actor_id!r}", f"use one of {', '.join(by_id) or '(no actors defined)'}")
        action = t.string("action", choices=ACTIONS)
        lane = by_id[actor_id].lane
        target = lane + (1 if action == "change_left" else -1)
        if not 0 <= target < net.main_lanes:
            raise t.fail("action", f"{action} from lane {lane} leaves the road", "pick the other direction or another lane")
        trig = t.table("trigger")
        assert trig is not None
        kind = trig.string("kind", choices=tuple(TRIGGER_THRESHOLDS))
        param = TRIGGER_THRESHOLDS[kind]
        threshold = trig.number(param, lo=0.0, hi=3600.0)
        trigger = Trigger(kind=kind, threshold=threshold, not_before_s=trig.number("not_before_s", 0.0, lo=0.0, hi=3600.0, unit=" s"))
        if kind == "distance_to_lane_end" and lane != -1:
            raise trig.fail(
                "kind",
                f"distance_to_lane_end needs an actor on a lane that ends, {actor_id!r} is on lane {lane}",
                "use another trigger kind",
            )
        trig.done()
        out.append(
            ManoeuvreSpec(
                index=i,
                actor_id=actor_id,
                action=action,
                trigger=trigger,
                desired_speed_mps=t.number("desired_speed_mps", None, lo=1.0, hi=60.0, unit=" m/s"),
                cut_in=t.boolean("cut_in", True),
            )
        )
        t.done()
    return tuple(out)
