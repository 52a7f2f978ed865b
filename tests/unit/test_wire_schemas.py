"""The JSON Schemas of the wire (``services/schemas/*.schema.json``) against the code that builds and checks the messages.

Every schema is a valid draft 2020-12 schema of the right name; messages made by the code's own
builders validate (gaze and button from :mod:`coop_sim.human.messages` and the committed sessions,
the LSL bridge's gaze, scenes from :func:`coop_sim.hmi.scene.scene_message`, feedback as the human
stage emits it, clock, sync and offsets as the buses build them); broken ones are refused; and on a
set of edge cases the schema and the code's checks (``parse_gaze``/``parse_button`` behind
``decode``, ``validate_scene``/``validate_feedback``, ``ClockMap.note_offset``) agree, except for
the documented cases a JSON Schema cannot say (an integral float such as ``12.0``, which JSON Schema
counts as an integer; pixels beyond the panel, which depend on the display set-up).

The bus module imports zenoh (not allowed in this tier): its message literals are read from its
source and evaluated here, so a field renamed there fails this test.
"""

from __future__ import annotations

import ast
import copy
import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st
from jsonschema import Draft202012Validator

from coop_sim.contracts import wire
from coop_sim.hmi.driver_input import offset_message
from coop_sim.hmi.scene import scene_message, validate_feedback, validate_scene
from coop_sim.human.clocks import ClockMap
from coop_sim.human.display import Display
from coop_sim.human.lsl_mapping import gaze_from_sample, load_mapping
from coop_sim.human.messages import ButtonPress, GazeSample, button_message, gaze_message, parse_button, parse_gaze
from coop_sim.human.session import read_session
from coop_sim.transport.payload import MAX_INT, BadMessage, decode
from coop_sim.world.road import Corridor
from tests.helpers import REPO
from tests.unit.builders import HIGHWAY
from tests.unit.test_human_stage import look_at, press_only
from tests.unit.test_human_stage import run as run_stage

SCHEMA_DIR = REPO / "services" / "schemas"
#: file stem -> the schema name it describes
FILES = {
    "gaze": wire.GAZE_SCHEMA, "button": wire.BUTTON_SCHEMA, "scene": wire.SCENE_SCHEMA, "feedback": wire.FEEDBACK_SCHEMA,
    "clock": wire.CLOCK_SCHEMA, "sync": wire.SYNC_SCHEMA, "clock-offset": wire.OFFSET_SCHEMA,
}  # fmt: skip
DISPLAY = Display()


def load(stem: str) -> dict[str, Any]:
    return json.loads((SCHEMA_DIR / f"{stem}.schema.json").read_text(encoding="utf-8"))


VALIDATORS = {stem: Draft202012Validator(load(stem)) for stem in FILES}


def valid(stem: str, message: Any) -> bool:
    return VALIDATORS[stem].is_valid(message)


def assert_valid(stem: str, message: Any) -> None:
    errors = [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in VALIDATORS[stem].iter_errors(message)]
    assert not errors, f"{stem}: {message} -> {errors}"


# --------------------------------------------------------------------------- the schemas themselves


def test_there_is_one_valid_draft_2020_12_schema_per_message_and_nothing_else() -> None:
    assert sorted(p.name for p in SCHEMA_DIR.glob("*.json")) == sorted(f"{s}.schema.json" for s in FILES)
    for stem, name in FILES.items():
        schema = load(stem)
        Draft202012Validator.check_schema(schema)
        assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
        assert schema["properties"]["schema"] == {"const": name}, f"{stem}: the versioned name of wire.py"
        assert "schema" in schema["required"]
        assert name in wire.SCHEMAS.values()
        for example in schema.get("examples", []):
            assert_valid(stem, example)


def test_every_field_has_a_description_with_its_unit() -> None:
    def fields(schema: dict[str, Any], where: str):
        for k, sub in schema.get("properties", {}).items():
            yield f"{where}.{k}", k, sub
            yield from fields(sub, f"{where}.{k}")
            if isinstance(sub.get("items"), dict):
                yield from fields(sub["items"], f"{where}.{k}[]")

    units = {"_us": "icroseconds", "_s": "econds", "_m": "etres", "_px": "ixels", "_mps": "etres per second", "_rad": "adians"}
    for stem in FILES:
        for where, key, sub in fields(load(stem), stem):
            if key == "schema":
                continue
            unit = next((u for suffix, u in units.items() if key.endswith(suffix)), None)
            if unit is not None:
                assert unit in sub.get("description", ""), f"{where}: say the unit ({unit}) in its description"


# --------------------------------------------------------------------------- the code's own messages


def test_gaze_and_button_messages_of_the_builders_validate() -> None:
    for s in (
        GazeSample(seq=0, t_s=0.1, panel="centre", x_px=960.0, y_px=540.0, valid=True),
        GazeSample(seq=7, t_s=12.3456, panel="left", x_px=0.0, y_px=1080.0, valid=True, source="lsl"),
        GazeSample(seq=8, t_s=12.4, panel="right", x_px=-5000.0, y_px=99999.0, valid=False, source="pointer"),
    ):
        m = gaze_message(s)
        assert_valid("gaze", m)
        parse_gaze(json.dumps(m).encode(), DISPLAY)
    for b in (ButtonPress(seq=0, t_s=1.3), ButtonPress(seq=MAX_INT, t_s=0.0, source="hmi-button")):
        assert_valid("button", button_message(b))


@pytest.mark.parametrize("path", sorted((REPO / "gaze").glob("*.gaze.jsonl")), ids=lambda p: p.name)
def test_every_line_of_the_committed_sessions_validates(path: Path) -> None:
    session = read_session(path)
    assert session.messages
    for line in path.read_text().splitlines()[1:]:
        m = json.loads(line)
        topic = m.pop("topic")  # the file's, not the wire's
        assert_valid(topic, m)
        assert_valid(topic, {**m, "source": "replay"})  # as the replay bridge's bus sends it


def test_the_lsl_bridges_gaze_validates() -> None:
    mapping = load_mapping(REPO / "gaze" / "lsl" / "coop_sim.toml")
    for sample in ([1, 0.5, 0.5, 1, 0.9], [0, 0.0, 1.0, 1, 1.0], [2, 0.3, 0.3, 0, 0.2], [1, 2.0, 0.5, 1, 0.9]):
        m = gaze_from_sample(mapping, sample, 4789.656123, 3, DISPLAY, -4788_950_000)
        assert m is not None
        assert_valid("gaze", m)


def _ego(**extra: Any) -> dict[str, Any]:
    return {
        "s_m": 300.0, "d_m": 3.5, "yaw_rad": 0.0, "lane": 1, "speed_mps": 28.0, "accel_mps2": -0.4, "length_m": 4.8, "width_m": 1.9,
        "indicator_left": False, "indicator_right": True, "brake_light": False, "behaviour": "keep", **extra,
    }  # fmt: skip


def _vehicle(vid: str, s: float, d: float, **extra: Any) -> dict[str, Any]:
    return {
        "vehicle_id": vid, "vtype": "car", "s_m": s, "d_m": d, "est_s_m": s + 0.3, "est_d_m": d, "yaw_rad": 0.01, "length_m": 4.5,
        "width_m": 1.8, "speed_mps": 27.0, "brake_light": False, "track_confirmed": True, **extra,
    }  # fmt: skip


RAMP = Corridor(
    x0_m=0.0, y0_m=0.0, lane_width_m=3.5, main_lanes=2, length_m=2000.0, has_ramp=True,
    lane_end_s_m={-1: 600.0, 0: 2000.0, 1: 2000.0}, lane_start_s_m={-1: 250.0},
    ramp_sd_m=tuple((200.0 + 10 * i, -12.0 + 0.2 * i) for i in range(40)),
)  # fmt: skip


def scenes() -> list[dict[str, Any]]:
    vehicles = [
        _vehicle("right_car", 340.0, 0.0, p_change_left=0.8, p_change_right=0.0, indicator_left=True),
        _vehicle("left_car", 360.0, 7.0, p_change_left=None, p_change_right=None, injected=True),
        _vehicle("far_behind", 100.0, 0.0),
        _vehicle("unconfirmed", 320.0, 0.0, track_confirmed=False),
        _vehicle("nan_speed", 330.0, 3.5, speed_mps=math.nan, est_speed_mps=math.nan),
    ]
    planned = _ego(plan_s_m=[310.0 + 10 * i for i in range(40)], plan_d_m=[3.5 + 0.05 * i for i in range(40)], behaviour="left")
    common = {"scenario": "s2_sports_car", "threshold": 0.5, "published_unix_ms": 1765664000123.4}
    return [
        scene_message(seq=1, t_s=0.1, mode="cooperative", corridor=HIGHWAY, ego=_ego(), vehicles=vehicles, bridge_online=True, **common),
        scene_message(seq=2, t_s=0.2, mode="automated", corridor=HIGHWAY, ego=planned, vehicles=[], bridge_online=None, **common),
        scene_message(seq=3, t_s=0.3, mode="reactive", corridor=RAMP, ego=_ego(behaviour=None), vehicles=vehicles, bridge_online=False,
                      scenario="s3_ramp_merge", threshold=0.5),
    ]  # fmt: skip


def test_scenes_of_the_builder_validate() -> None:
    built = scenes()
    assert built[0]["vehicles"] and built[1]["plan"] and built[2]["road"]["ramp_sd_m"], "the cases cover vehicles, a plan and a ramp"
    for m in built:
        assert validate_scene(m) is None
        assert_valid("scene", json.loads(json.dumps(m)))  # as it crosses the wire


def test_a_scene_carries_each_vehicles_indicators_as_sumo_signals_them() -> None:
    shown = {v["id"]: v for v in scenes()[0]["vehicles"]}
    assert (shown["right_car"]["indicator_left"], shown["right_car"]["indicator_right"]) == (True, False)
    assert (shown["left_car"]["indicator_left"], shown["left_car"]["indicator_right"]) == (False, False)
    bad = scenes()[0]
    bad["vehicles"][0]["indicator_right"] = "on"
    assert validate_scene(bad) == "vehicles.indicator_right not true or false"


def bus_literal(function: str, **names: Any) -> dict[str, Any]:
    """The ``{"schema": ..., ...}`` message literal built in ``function`` of the Zenoh bus module
    (read from its source: importing it would import zenoh), evaluated with ``names``."""
    return module_literal(REPO / "coop_sim" / "transport" / "zenoh_bus.py", function, **names)


def module_literal(path: Path, function: str, **names: Any) -> dict[str, Any]:
    tree = ast.parse(path.read_text())
    for fn in ast.walk(tree):
        if isinstance(fn, ast.FunctionDef) and fn.name == function:
            for node in ast.walk(fn):
                if isinstance(node, ast.Dict) and any(isinstance(k, ast.Constant) and k.value == "schema" for k in node.keys):
                    env = {**vars(wire), "wire": wire, "int": int, **names}
                    return eval(compile(ast.Expression(node), str(path), "eval"), env)  # our own source
    raise AssertionError(f"no message literal in {function} of {path}")


def test_feedback_as_the_human_stage_emits_it_validates() -> None:
    cases = [
        look_at("right_car", 5, seq0=0),  # selected
        press_only(5, seq=0),  # no valid gaze
        look_at("lead", 5, seq0=0),  # same lane
        [*look_at("right_car", 5, seq0=0), *look_at("right_car", 9, seq0=10)],  # selected, cancelled
    ]
    reasons = set()
    for messages in cases:
        source, _, events = run_stage(messages, steps=10)
        for item in source.feedback:
            m = bus_literal("publish_feedback", feedback=item, now_ms=1765664000123.4)  # the service's envelope
            assert_valid("feedback", json.loads(json.dumps(m)))
            assert validate_feedback(m) is None
            reasons.add(item["reason"])
        for e in events:
            if e.kind == "feedback":
                assert_valid("feedback", {"schema": wire.FEEDBACK_SCHEMA, **json.loads(e.detail)})  # what a replay shows
    assert reasons == {"selected", "no valid gaze", "same lane", "cancelled"}
    for reason in wire.FEEDBACK_REASONS:
        assert_valid("feedback", {"schema": wire.FEEDBACK_SCHEMA, "t_s": 2.5, "selected": None, "reason": reason, "detail": "x" * 1000})


def test_clock_sync_and_offsets_as_the_buses_build_them_validate() -> None:
    from coop_sim.transport.lockstep import SyncCounter, clock_payload, clock_time_us

    assert_valid("clock", json.loads(clock_payload(1_300_000)))
    assert clock_time_us(clock_payload(1_300_000)) == 1_300_000
    counter = SyncCounter("replay")
    for topic in ["gaze"] * 6 + ["button"]:
        counter.published(topic)
    sync = json.loads(counter.sync(1_300_000))
    assert_valid("sync", sync)
    assert (sync["gaze"], sync["buttons"]) == (6, 1)
    assert_valid("sync", json.loads(counter.sync(0)))
    lsl = SimpleNamespace(bridge_name="lsl", session_name="s")
    off = bus_literal("publish_offset", self=lsl, offset_us=-4788_950_000, extra={"stream": "Tobii", "time_correction_s": 0.0012})
    assert_valid("clock-offset", off)
    assert ClockMap().note_offset(off)
    # the HMI service's offsets of the driver view's button and pointer
    for page in (None, (-12, 840)):
        assert_valid("clock-offset", offset_message("hmi-button", 1_234_567, page))


# --------------------------------------------------------------------------- broken messages are refused

GAZE = {"schema": "coop.gaze/1", "source": "mytracker", "seq": 3, "device_time_us": 1_300_000, "clock_offset_us": 5,
        "panel": "centre", "x_px": 958.6, "y_px": 597.2, "valid": True}  # fmt: skip
BUTTON = {"schema": "coop.button/1", "source": "mytracker", "seq": 0, "device_time_us": 1_300_000, "clock_offset_us": 5}
FEEDBACK = {"schema": "coop.feedback/1", "t_s": 1.3, "selected": "sports_car", "direction": "left", "reason": "selected"}
CLOCK = {"schema": "coop.clock/1", "t_us": 1_300_000}
SYNC = {"schema": "coop.sync/1", "source": "replay", "up_to_us": 1_300_000, "gaze": 6, "buttons": 1}
OFFSET = {"schema": "coop.clock-offset/1", "source": "mytracker", "offset_us": -5}
GOOD = {"gaze": GAZE, "button": BUTTON, "feedback": FEEDBACK, "clock": CLOCK, "sync": SYNC, "clock-offset": OFFSET}


def test_a_message_without_a_required_field_or_with_another_schema_is_refused() -> None:
    good = {**GOOD, "scene": json.loads(json.dumps(scenes()[0]))}
    for stem, m in good.items():
        assert_valid(stem, m)
        for field in VALIDATORS[stem].schema["required"]:
            assert not valid(stem, {k: v for k, v in m.items() if k != field}), f"{stem} without {field}"
        for other in FILES.values():
            if other != m["schema"]:
                assert not valid(stem, {**m, "schema": other})


@pytest.mark.parametrize(
    ("stem", "field", "value"),
    [
        ("gaze", "seq", -1), ("gaze", "seq", 2**53 + 1), ("gaze", "seq", "3"), ("gaze", "seq", True), ("gaze", "device_time_us", 1.5),
        ("gaze", "x_px", -0.01), ("gaze", "x_px", "958"), ("gaze", "valid", 1), ("gaze", "valid", None), ("gaze", "panel", 1),
        ("gaze", "source", "my tracker"), ("gaze", "source", "x" * 65), ("gaze", "source", "bridge\n"), ("gaze", "clock_offset_us", 0.5),
        ("gaze", "extra", [[1]]), ("gaze", "extra", {"a": {"b": 1}}),
        ("button", "device_time_us", -1), ("button", "seq", None), ("button", "input", "x" * 65),
        ("clock", "t_us", -1), ("clock", "t_us", "0"),
        ("sync", "gaze", 65537), ("sync", "buttons", -1), ("sync", "up_to_us", None), ("sync", "source", "a/b"),
        ("clock-offset", "offset_us", "5"), ("clock-offset", "offset_us", False), ("clock-offset", "source", 3),
        ("feedback", "t_s", 1e8), ("feedback", "reason", "x" * 65), ("feedback", "direction", "up"), ("feedback", "selected", 3),
        ("feedback", "detail", "x" * 1001), ("feedback", "extra", [[[1]]]),
    ],
)  # fmt: skip
def test_a_bad_field_is_refused(stem: str, field: str, value: Any) -> None:
    assert not valid(stem, {**GOOD[stem], field: value})


# --------------------------------------------------------------------------- the schema and the code agree


def _strict_json(text: str) -> Any:
    """The JSON document (None: not JSON, e.g. NaN, which no schema applies to)."""
    try:
        return json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
    except ValueError:
        return None


class _EverySourcePublishedZero(dict):
    """Offsets as if every source had published 0 on its offset key."""

    def get(self, key: Any, default: Any = None) -> Any:
        return 0


def code_accepts(topic: str, text: str) -> bool:
    """The service's path: decode (limits), the clock map (a message with a source needs an integer
    offset; tolerance out of the way), then the parser's field checks."""
    clocks = ClockMap(tolerance_s=1e12, log=lambda line: None)
    clocks.offsets = _EverySourcePublishedZero()
    try:
        m = clocks.to_sim(topic, decode(text.encode(), topic), 0.0)
        if m is None:
            return False
        if topic == "gaze":
            parse_gaze(m, DISPLAY)
        else:
            parse_button(m)
    except BadMessage:
        return False
    return True


def _with(base: dict[str, Any], **changes: Any) -> str:
    m = {**base, **changes}
    return json.dumps({k: v for k, v in m.items() if v is not DROP})


DROP = object()
#: (topic, JSON text): both accept or both refuse
EDGES = [
    ("gaze", _with(GAZE)), ("gaze", _with(GAZE, source=DROP, clock_offset_us=DROP)), ("gaze", _with(GAZE, source="")),
    ("gaze", _with(GAZE, source="a.b-c_9" + "x" * 57)), ("gaze", _with(GAZE, source="x" * 65)), ("gaze", _with(GAZE, source="é")),
    ("gaze", _with(GAZE, source="a\n")), ("gaze", _with(GAZE, source=None)),
    ("gaze", _with(GAZE, seq=0)), ("gaze", _with(GAZE, seq=-1)), ("gaze", _with(GAZE, seq=2**53)), ("gaze", _with(GAZE, seq=2**53 + 1)),
    ("gaze", _with(GAZE, seq=True)), ("gaze", _with(GAZE, seq="1")), ("gaze", _with(GAZE, seq=None)), ("gaze", _with(GAZE, seq=DROP)),
    ("gaze", _with(GAZE, device_time_us=0)), ("gaze", _with(GAZE, device_time_us=-1)), ("gaze", _with(GAZE, device_time_us=0.5)),
    ("gaze", _with(GAZE, device_time_us=DROP)), ("gaze", _with(GAZE, clock_offset_us=None)), ("gaze", _with(GAZE, clock_offset_us="5")),
    ("gaze", _with(GAZE, clock_offset_us=-1_300_000)), ("gaze", _with(GAZE, clock_offset_us=2**53 + 1)),
    ("gaze", _with(GAZE, source=DROP, sim_time_us=5)), ("gaze", _with(GAZE, source=DROP, sim_time_us=-5)),
    ("gaze", _with(GAZE, source=DROP, sim_time_us="5")),
    ("gaze", _with(GAZE, panel="left")), ("gaze", _with(GAZE, panel="right")), ("gaze", _with(GAZE, panel=DROP)),
    ("gaze", _with(GAZE, panel=0)), ("gaze", _with(GAZE, panel=None)),
    ("gaze", _with(GAZE, x_px=0)), ("gaze", _with(GAZE, x_px=0.0, y_px=0)), ("gaze", _with(GAZE, x_px=-0.001)),
    ("gaze", _with(GAZE, y_px=-1)), ("gaze", _with(GAZE, x_px=1920, y_px=1080)), ("gaze", _with(GAZE, x_px="1")),
    ("gaze", _with(GAZE, x_px=True)), ("gaze", _with(GAZE, x_px=None)), ("gaze", _with(GAZE, y_px=DROP)),
    ("gaze", _with(GAZE, valid=False, x_px=-1e5, y_px=1e5)), ("gaze", _with(GAZE, valid=False, x_px=-1e5 - 1)),
    ("gaze", _with(GAZE, valid=False, y_px=2e5)), ("gaze", _with(GAZE, valid=False, x_px=-3)),
    ("gaze", _with(GAZE, valid=0)), ("gaze", _with(GAZE, valid="true")), ("gaze", _with(GAZE, valid=None)), ("gaze", _with(GAZE, valid=DROP)),
    ("gaze", _with(GAZE, schema="coop.gaze/2")), ("gaze", _with(GAZE, schema=DROP)), ("gaze", _with(GAZE, schema="coop.button/1")),
    ("gaze", _with(GAZE, confidence=0.7, pointer=True)), ("gaze", _with(GAZE, extra=[1, "a", None])), ("gaze", _with(GAZE, extra={"a": 1})),
    ("gaze", _with(GAZE, extra=[[1]])), ("gaze", _with(GAZE, extra={"a": [1]})),
    ("gaze", "[1, 2]"), ("gaze", '"gaze"'), ("gaze", "{}"),
    ("button", _with(BUTTON)), ("button", _with(BUTTON, source=DROP, clock_offset_us=DROP)), ("button", _with(BUTTON, input="space")),
    ("button", _with(BUTTON, seq=-1)), ("button", _with(BUTTON, seq=2**53 + 1)), ("button", _with(BUTTON, seq=False)),
    ("button", _with(BUTTON, device_time_us=DROP)), ("button", _with(BUTTON, device_time_us="1")), ("button", _with(BUTTON, seq=DROP)),
    ("button", _with(BUTTON, source="a b")), ("button", _with(BUTTON, schema="coop.gaze/1")), ("button", _with(BUTTON, extra=[[0]])),
    ("button", _with(BUTTON, source=DROP, sim_time_us=2**53 + 1)), ("button", _with(BUTTON, clock_offset_us=1.5)),
]  # fmt: skip
#: what JSON Schema cannot say: (topic, JSON text, the schema accepts, the service accepts)
DOCUMENTED = [
    ("gaze", _with(GAZE, seq=3.0), True, False),  # an integral float is an integer to JSON Schema, not to the code
    ("gaze", _with(GAZE, device_time_us=1e6), True, False),
    ("button", _with(BUTTON, seq=0.0), True, False),
    ("gaze", _with(GAZE, x_px=1920.5), True, False),  # beyond the panel: its width is the display set-up's, not the schema's
    ("gaze", _with(GAZE, y_px=1081), True, False),
    ("gaze", _with(GAZE, panel="rear"), True, False),  # the panel names are the display set-up's
    ("gaze", _with(GAZE, device_time_us=0, clock_offset_us=-1), True, False),  # maps to before the simulation's start
    ("gaze", _with(GAZE, clock_offset_us=-(2**53)), True, False),
    ("button", _with(BUTTON, sim_time_us="5"), False, True),  # with a source the service replaces sim_time_us (a bridge leaves it out)
]


@pytest.mark.parametrize(("topic", "text"), EDGES)
def test_the_schema_and_the_parser_agree(topic: str, text: str) -> None:
    doc = _strict_json(text)
    assert valid(topic, doc) == code_accepts(topic, text), text


@pytest.mark.parametrize(("topic", "text", "schema_accepts", "service_accepts"), DOCUMENTED)
def test_where_a_schema_cannot_follow_the_service_the_gap_is_the_documented_one(
    topic: str, text: str, schema_accepts: bool, service_accepts: bool
) -> None:
    assert (valid(topic, _strict_json(text)), code_accepts(topic, text)) == (schema_accepts, service_accepts), text


def test_refusals_before_any_field_are_the_decoders() -> None:
    # not JSON to a schema at all (NaN, a repeated key keeps the last value), or beyond the size limit
    for text in ('{"schema": "coop.gaze/1", "x_px": NaN}', _with(GAZE, x_px=DROP)[:-1] + ', "x_px": 1, "x_px": 2}'):
        assert not code_accepts("gaze", text)
    assert not code_accepts("gaze", _with(GAZE, extra="x" * 5000)), "over 4096 bytes"
    assert valid("gaze", json.loads(_with(GAZE, extra="x" * 5000))), "the byte limit is in the description, not the schema"


FIELD_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-(2**54), 2**54), st.integers(-3, 3),
    st.floats(allow_nan=False, allow_infinity=False), st.floats(-1.0, 2000.0), st.sampled_from(["", "left", "centre", "x", "a b", "1"]),
    st.lists(st.integers(0, 3), max_size=2), st.just([[1]]), st.just({"a": 1}),
)  # fmt: skip


def _schema_can_say(m: dict[str, Any]) -> bool:
    """Whether ``m`` is outside the documented gaps (integral floats in integer fields, pixels
    beyond the panel, panel names, a mapped time before 0, a live bridge's own sim_time_us)."""
    for k in ("seq", "device_time_us", "sim_time_us", "clock_offset_us"):
        if isinstance(m.get(k), float):
            return False
    if "source" in m:
        if "sim_time_us" in m:
            return False
        t, off = m.get("device_time_us"), m.get("clock_offset_us", 0)
        if all(isinstance(x, int) and not isinstance(x, bool) for x in (t, off)) and not 0 <= t + off <= MAX_INT:
            return False
    p = m.get("panel")
    if isinstance(p, str) and p not in {q.name for q in DISPLAY.panels}:
        return False
    if m.get("valid") is True and isinstance(p, str) and p in {q.name for q in DISPLAY.panels}:
        panel = DISPLAY.panel(p)
        for k, hi in (("x_px", panel.width_px), ("y_px", panel.height_px)):
            v = m.get(k)
            if isinstance(v, int | float) and not isinstance(v, bool) and v > hi:
                return False
    return True


@given(
    st.dictionaries(st.sampled_from([*sorted(GAZE), "sim_time_us", "extra"]), FIELD_VALUES, max_size=4),
    st.sets(st.sampled_from(sorted(GAZE))),
)
def test_the_schema_and_the_parser_agree_on_random_gaze(changes: dict[str, Any], dropped: set[str]) -> None:
    m = {k: v for k, v in {**GAZE, **changes}.items() if k not in dropped}
    text = json.dumps(m)
    if _schema_can_say(json.loads(text)):
        assert valid("gaze", json.loads(text)) == code_accepts("gaze", text), text


@given(
    st.dictionaries(st.sampled_from([*sorted(BUTTON), "sim_time_us", "input"]), FIELD_VALUES, max_size=3),
    st.sets(st.sampled_from(sorted(BUTTON))),
)
def test_the_schema_and_the_parser_agree_on_random_buttons(changes: dict[str, Any], dropped: set[str]) -> None:
    m = {k: v for k, v in {**BUTTON, **changes}.items() if k not in dropped}
    if "input" in m and not (isinstance(m["input"], str) and len(m["input"]) <= 64):
        m["input"] = "space"  # informational: only the schema types it
    text = json.dumps(m)
    if _schema_can_say(json.loads(text)):
        assert valid("button", json.loads(text)) == code_accepts("button", text), text


def _scene_edges() -> list[dict[str, Any]]:
    base = json.loads(json.dumps(scenes()[0]))
    out = []

    def edit(fn) -> None:
        m = copy.deepcopy(base)
        fn(m)
        out.append(m)

    v, ego, road = "vehicles", "ego", "road"
    edit(lambda m: None)
    edit(lambda m: m.update(t_s=1e7 + 1))
    edit(lambda m: m.update(t_s=-1e7))
    edit(lambda m: m.pop("t_s"))
    edit(lambda m: m.update(seq=None, published_unix_ms=None, scenario=None, mode=None, bridge_online=None, prediction_threshold=None))
    edit(lambda m: m.update(seq=2**53 + 1))
    edit(lambda m: m.update(published_unix_ms=1e15 + 1))
    edit(lambda m: m.update(scenario="x" * 65))
    edit(lambda m: m.update(bridge_online=1))
    edit(lambda m: m.update(plan=None))
    edit(lambda m: m.update(plan={"sd_m": [[1, 2]]}))
    edit(lambda m: m.update(plan={"behaviour": "keep"}))
    edit(lambda m: m.update(plan={"sd_m": [[1, 2, 3]]}))
    edit(lambda m: m.update(plan={"sd_m": [[1, True]]}))
    edit(lambda m: m.update(plan={"sd_m": [[0, 0]] * 401}))
    edit(lambda m: m.update(plan=[1]))
    edit(lambda m: m[ego].pop("accel_mps2"))
    edit(lambda m: m[ego].pop("speed_mps"))
    edit(lambda m: m[ego].update(brake_light=None))
    edit(lambda m: m[ego].update(lane=None, behaviour=None))
    edit(lambda m: m[ego].update(behaviour=3))
    edit(lambda m: m.pop(ego))
    edit(lambda m: m[road].update(lanes=[]))
    edit(lambda m: m[road].update(lanes=m[road]["lanes"] * 6))
    edit(lambda m: m[road].pop("lanes"))
    edit(lambda m: m[road].update(lane_width_m=None, ramp_sd_m=None))
    edit(lambda m: m[road].update(ramp_sd_m=[[1, "2"]]))
    edit(lambda m: m[road]["lanes"][0].pop("end_s_m"))
    edit(lambda m: m[road]["lanes"].append(3))
    edit(lambda m: m.update(vehicles=[]))
    edit(lambda m: m.update(vehicles=m[v] * 501))
    edit(lambda m: m[v][0].update(predicted="up"))
    edit(lambda m: m[v][0].update(predicted=None, speed_mps=None, p_change_left=None, brake_light=None))
    edit(lambda m: m[v][0].pop("predicted"))
    edit(lambda m: m[v][0].pop("selected"))
    edit(lambda m: m[v][0].update(selected=None))
    edit(lambda m: m[v][0].update(id=7))
    edit(lambda m: m[v][0].update(s_m=-2e7))
    edit(lambda m: m[v].append("car"))
    edit(lambda m: m.update(extra={"any": [{"thing": 1}]}))
    return out


@pytest.mark.parametrize("message", _scene_edges(), ids=lambda m: str(len(json.dumps(m))))
def test_the_scene_schema_and_the_hmi_agree(message: dict[str, Any]) -> None:
    assert valid("scene", message) == (validate_scene(message) is None), json.dumps(message)[:300]


@pytest.mark.parametrize(
    "changes",
    [
        {}, {"selected": None, "direction": None}, {"direction": "right"}, {"direction": "up"}, {"t_s": 1e7}, {"t_s": 1e7 + 1},
        {"t_s": "1"}, {"t_s": None}, {"reason": "a reason of the future"}, {"reason": "x" * 65}, {"reason": None},
        {"selected": 3}, {"selected": "x" * 64}, {"selected": "x" * 65}, {"detail": "x" * 1000}, {"detail": "x" * 1001},
        {"detail": None}, {"detail": 3}, {"schema": "coop.scene/1"}, {"extra": [{"a": 1}]}, {"published_unix_ms": 1765664000123.4},
        {"published_unix_ms": None}, {"published_unix_ms": "now"}, {"published_unix_ms": 1e16},
    ],
)  # fmt: skip
def test_the_feedback_schema_and_the_hmi_agree(changes: dict[str, Any]) -> None:
    m = {**FEEDBACK, **changes}
    assert valid("feedback", m) == (validate_feedback(m) is None), m
    for k in ("t_s", "reason"):
        assert not valid("feedback", {a: b for a, b in m.items() if a != k}) and validate_feedback({a: b for a, b in m.items() if a != k})


@pytest.mark.parametrize(
    "changes",
    [{}, {"offset_us": 0}, {"offset_us": -(2**53)}, {"offset_us": 1.5}, {"offset_us": True}, {"offset_us": None}, {"offset_us": "1"},
     {"source": ""}, {"source": 3}, {"source": None}, {"rtt_us": None, "stream": "Tobii", "time_correction_s": 0.001}],
)  # fmt: skip
def test_the_offset_schema_and_the_clock_map_agree(changes: dict[str, Any]) -> None:
    m = {**OFFSET, **changes}
    assert valid("clock-offset", m) == ClockMap().note_offset(decode(json.dumps(m).encode(), "offset")), m


def test_clock_and_sync_fields_within_the_buses_limits() -> None:
    sync = load("sync")["properties"]
    assert sync["gaze"]["maximum"] == 65536 and sync["buttons"]["maximum"] == 4096, "the service's INBOX_LIMITS"
    from coop_sim.transport.lockstep import INBOX_LIMITS

    assert INBOX_LIMITS == {"gaze": 65536, "button": 4096, "sync": 4096}
    assert load("clock")["properties"]["t_us"]["maximum"] == MAX_INT
