"""Scenario files (TOML): loading, variants, overrides and validation.

A scenario is read into a raw dict, variant parameters sampled by seed and ``--set`` overrides are
applied to that dict by dotted path, and only then is it validated into the frozen specs of
:mod:`coop_sim.scenario.model`. Every error names the file, the field and the fix. The format is
documented in ``scenarios/README.md``.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Any

from coop_sim import toml_text
from coop_sim.contracts.columns import MAX_SEED
from coop_sim.contracts.errors import PlannerError, ScenarioError
from coop_sim.human.selection import SelectionConfig
from coop_sim.human.virtual_driver import DriverSpec
from coop_sim.paths import scenarios_dir
from coop_sim.perception.tracker import SensorConfig
from coop_sim.planning.registry import flatten_table, planner_from_table
from coop_sim.prediction.predictor import PredictionConfig
from coop_sim.scenario.lane_changes import forced_reason, lane_change_model
from coop_sim.scenario.limits import check_vehicle_limits
from coop_sim.scenario.model import (
    ACTIONS,
    ACTOR_TYPES,
    TRIGGER_THRESHOLDS,
    VTYPE_DIMENSIONS_M,
    ActorSpec,
    BackgroundSpec,
    EgoSpec,
    InjectionSpec,
    ManoeuvreSpec,
    PlannerSpec,
    Scenario,
    Trigger,
)  # fmt: skip
from coop_sim.scenario.networks import NETWORKS, NetworkInfo
from coop_sim.scenario.toml_table import Table, parse_override, sample_variant, set_path

__all__ = ["Scenario", "ScenarioError", "from_dict", "load", "resolve_path", "scenario_names"]


def scenario_names() -> list[str]:
    """The scenarios that ship with coop-sim (``scenarios/<name>.toml``)."""
    return sorted(p.stem for p in scenarios_dir().glob("*.toml"))


def resolve_path(name_or_path: str | Path) -> Path:
    """A scenario file path, or the name of one in ``scenarios/``."""
    path = Path(name_or_path)
    if path.exists():
        return path
    named = scenarios_dir() / f"{name_or_path}.toml"
    if named.exists():
        return named
    raise ScenarioError(f"scenario {str(name_or_path)!r} not found: give a path to a .toml file or one of {', '.join(scenario_names())}")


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
        raw = toml_text.parse(text)
    except toml_text.TomlError as exc:
        raise ScenarioError(f"{origin}: not valid TOML ({exc})") from None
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
    top = Table(raw, "", origin)
    file_seed = top.integer("seed", 0, lo=0, hi=MAX_SEED)
    run_seed = file_seed if seed is None else seed
    if run_seed < 0:
        raise ScenarioError(f"{origin}: seed {run_seed} is negative; use 0 (nominal) or a positive seed")
    if run_seed > MAX_SEED:
        raise ScenarioError(f"{origin}: seed {run_seed} is beyond SUMO's seeds (a 32-bit integer); use 0 (nominal) to {MAX_SEED}")
    variant_values = sample_variant(raw, run_seed, origin)
    for vpath, value in variant_values.items():
        set_path(raw, vpath, value, f"{origin} (variants.{vpath})")
    for text in overrides:
        key, value = parse_override(text)
        if key == "seed":  # it picks the variant before any override applies: an override would be ignored
            raise ScenarioError(f"{origin}: --set seed={value!r}: the seed is not a scenario value to override; use --seed N instead")
        set_path(raw, key, value, f"{origin} (--set {key})")
    raw["seed"] = run_seed
    return _validate(raw, origin, run_seed, variant_values, file_sha256, tuple(overrides))


def _validate(
    raw: dict[str, Any], origin: str, seed: int, variant_values: dict[str, Any], sha: str, overrides: tuple[str, ...] = ()
) -> Scenario:
    top = Table(raw, "", origin)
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

    ego = _ego(top, net)
    actors = _actors(top, net, ego, origin)
    manoeuvres = _manoeuvres(top, net, actors, origin)
    check_vehicle_limits(origin, net, ego, actors, manoeuvres)
    background = _background(top, net)
    sensor = _config_table(top, "sensor", SensorConfig)
    prediction = _config_table(top, "prediction", PredictionConfig)
    selection = _config_table(top, "selection", SelectionConfig)
    injections = _injections(top, actors, origin)
    driver = _config_table(top, "driver", DriverSpec)
    try:  # [planner]: a registered planner's name and its parameters
        table = top.raw("planner", {})
        choice = planner_from_table(table)
    except PlannerError as exc:
        raise ScenarioError(f"{origin}: {exc}") from None
    values = flatten_table({k: v for k, v in table.items() if k != "name"})
    planner = PlannerSpec(name=choice.name, values=tuple(sorted(values.items())), params_json=choice.params_json())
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
        selection=selection,
        injections=injections,
        driver=driver,
        planner=planner,
        variant_values=variant_values,
        overrides=overrides,
        resolved=json.loads(json.dumps(raw)),
        file_sha256=sha,
    )


def _ego(top: Table, net: NetworkInfo) -> EgoSpec:
    ego_t = top.table("ego")
    assert ego_t is not None
    ego = EgoSpec(
        lane=_lane(ego_t, "lane", net, allow_ramp=False),
        s_m=ego_t.number("s_m", lo=20.0, hi=net.length_m - 100.0, unit=" m"),
        speed_mps=ego_t.number("speed_mps", lo=0.0, hi=60.0, unit=" m/s"),
        desired_speed_mps=ego_t.number("desired_speed_mps", lo=1.0, hi=60.0, unit=" m/s"),
    )
    ego_t.done()
    _check_speed(ego_t, ego.speed_mps, ego.desired_speed_mps, net)
    return ego


def _background(top: Table, net: NetworkInfo) -> BackgroundSpec | None:
    bg_t = top.table("background", None)
    if bg_t is None:
        return None
    speeds = bg_t.raw("speed_range_mps", [24.0, 34.0])
    if not (
        isinstance(speeds, list)
        and len(speeds) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in speeds)
        and 0 < speeds[0] <= speeds[1] <= net.speed_limit_mps
    ):
        raise bg_t.fail(
            "speed_range_mps",
            f"expected [lo, hi] in m/s with 0 < lo <= hi <= {net.speed_limit_mps:g} (the speed limit), got {speeds!r}",
            "write e.g. [24.0, 34.0]",
        )
    background = BackgroundSpec(
        density_veh_per_km_lane=bg_t.number("density_veh_per_km_lane", 6.0, lo=0.0, hi=60.0),
        inflow_veh_per_h=bg_t.number("inflow_veh_per_h", 0.0, lo=0.0, hi=7200.0),
        speed_range_mps=(float(speeds[0]), float(speeds[1])),
        truck_share=bg_t.number("truck_share", 0.15, lo=0.0, hi=1.0),
        clearance_m=bg_t.number("clearance_m", 40.0, lo=0.0, hi=500.0, unit=" m"),
    )
    bg_t.done()
    return background


def _config_table(top: Table, key: str, cls: type) -> Any:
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


def _injections(top: Table, actors: tuple[ActorSpec, ...], origin: str) -> tuple[InjectionSpec, ...]:
    raw_list = top.raw("injections", [])
    if not isinstance(raw_list, list):
        raise top.fail("injections", "must be an array of tables", "write each as [[injections]]")
    ids = {a.actor_id for a in actors}
    out = []
    for i, item in enumerate(raw_list):
        t = Table(item, f"injections[{i}]", origin)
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


def _check_speed(t: Table, speed_mps: float, desired_speed_mps: float, net: NetworkInfo) -> None:
    if speed_mps > net.speed_limit_mps + 1e-9:
        raise t.fail(
            "speed_mps",
            f"{speed_mps:g} m/s is above the speed limit of network {net.name} ({net.speed_limit_mps:g} m/s): SUMO refuses to insert a vehicle faster",
            f"use speed_mps <= {net.speed_limit_mps:g}",
        )
    if speed_mps > desired_speed_mps + 1e-9:
        raise t.fail(
            "speed_mps",
            f"{speed_mps:g} m/s is above desired_speed_mps {desired_speed_mps:g} m/s (SUMO cannot insert a vehicle faster than it wants to go)",
            "lower speed_mps or raise desired_speed_mps (in [variants], link both with '+')",
        )


def _lane(t: Table, key: str, net: NetworkInfo, *, allow_ramp: bool) -> int:
    lo = -1 if (allow_ramp and net.has_ramp) else 0
    lane = t.integer(key)
    if not lo <= lane < net.main_lanes:
        ramp = " (-1 is the acceleration lane)" if lo == -1 else ""
        raise t.fail(key, f"network {net.name} has no lane {lane}", f"use a lane in {lo}..{net.main_lanes - 1}{ramp}")
    return lane


def _actors(top: Table, net: NetworkInfo, ego: EgoSpec, origin: str) -> tuple[ActorSpec, ...]:
    raw_list = top.raw("actors", [])
    if not isinstance(raw_list, list):
        raise top.fail("actors", "must be an array of tables", "write each actor as [[actors]]")
    out: list[ActorSpec] = []
    for i, item in enumerate(raw_list):
        t = Table(item, f"actors[{i}]", origin)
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
            # 0: a stationary vehicle (broken down, the end of a standing queue)
            desired_speed_mps=t.number("desired_speed_mps", lo=0.0, hi=60.0, unit=" m/s"),
            lane_changes=t.boolean("lane_changes", False),
            lane_change_model=lane_change_model(t),
            min_gap_m=t.number("min_gap_m", None, lo=0.0, hi=50.0, unit=" m"),
        )
        _check_speed(t, spec.speed_mps, spec.desired_speed_mps, net)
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


def _manoeuvres(top: Table, net: NetworkInfo, actors: tuple[ActorSpec, ...], origin: str) -> tuple[ManoeuvreSpec, ...]:
    raw_list = top.raw("manoeuvres", [])
    if not isinstance(raw_list, list):
        raise top.fail("manoeuvres", "must be an array of tables", "write each as [[manoeuvres]]")
    by_id = {a.actor_id: a for a in actors}
    out = []
    for i, item in enumerate(raw_list):
        t = Table(item, f"manoeuvres[{i}]", origin)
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
                forced=forced_reason(t, by_id[actor_id]),
                lane_change_model=lane_change_model(t),
            )
        )
        t.done()
    return tuple(out)
