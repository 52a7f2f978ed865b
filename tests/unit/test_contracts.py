"""The contracts that cross a boundary: the page's generated copy, directions, units."""

from __future__ import annotations

import pytest

from coop_sim.contracts import wire
from coop_sim.contracts.columns import COLUMN_KINDS, EGO_COLUMNS, EVENT_COLUMNS, VEHICLE_COLUMNS, unit_of
from coop_sim.contracts.direction import Direction, behaviour_of, direction_from_side, label
from coop_sim.paths import hmi_page_dir


def test_the_pages_contract_module_is_generated_from_the_python_one() -> None:
    path = hmi_page_dir() / "js" / "contracts.js"
    assert path.read_text() == wire.js_module(), f"{path} is stale: run `make contracts` (python -m coop_sim.contracts.wire)"


def test_every_feedback_reason_the_code_sends_has_a_text() -> None:
    sent = (
        wire.SELECTED,
        wire.CANCELLED,
        wire.REJECTED,
        wire.SAME_LANE,
        wire.NO_VALID_GAZE,
        wire.NOTHING_NEAR,
        wire.AMBIGUOUS,
        wire.PRESS_TOO_OLD,
    )
    assert set(sent) == set(wire.FEEDBACK_REASONS)


def test_key_expressions() -> None:
    assert wire.key("s2-demo_1", wire.GAZE) == "coop/v1/s2-demo_1/gaze"
    assert wire.bridge_token("s", "replay") == "coop/v1/s/bridge/replay"
    with pytest.raises(ValueError, match="letters, digits"):
        wire.key("a/b", wire.GAZE)


def test_directions_have_one_spelling() -> None:
    assert Direction.LEFT == 1 and Direction.RIGHT == -1
    assert label(1) == "left" and label(-1) == "right" and Direction.from_label("left") is Direction.LEFT
    assert [behaviour_of(d) for d in (1, 0, -1)] == ["left", "keep", "right"]
    # a vehicle right of the ego's lane (lower lane number, the ramp included) would change left
    assert direction_from_side(0, 1) is Direction.LEFT and direction_from_side(-1, 0) is Direction.LEFT
    assert direction_from_side(2, 1) is Direction.RIGHT and direction_from_side(1, 1) is None
    with pytest.raises(ValueError):
        label(0)


def test_every_result_column_has_a_type_and_its_unit_in_its_name() -> None:
    assert unit_of("peak_decel_mps2") == "m/s^2" and unit_of("t_s") == "s" and unit_of("gap_m") == "m" and unit_of("lane") is None
    columns = set(EGO_COLUMNS) | set(VEHICLE_COLUMNS) | set(EVENT_COLUMNS)
    assert set(COLUMN_KINDS.values()) <= {"str", "int", "bool", "list"}
    assert {"t_s", "vehicle_id", "kind", "detail"} <= columns
