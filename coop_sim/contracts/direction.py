"""Lane-change directions and the ego's behaviours: the one place their names are written.

A direction is +1 (to the left, towards higher lane numbers) or -1 (to the right); lane 0 is the
rightmost main lane. The ego's behaviours (the prediction's alternatives) are "keep", "left" and
"right".
"""

from __future__ import annotations

from enum import IntEnum


class Direction(IntEnum):
    LEFT = 1
    RIGHT = -1

    @property
    def label(self) -> str:
        """ "left" or "right" (events, feedback, scene messages)."""
        return "left" if self is Direction.LEFT else "right"

    @classmethod
    def of(cls, value: int) -> Direction | None:
        """The direction of a signed offset (+: left, -: right, 0: None)."""
        return cls.LEFT if value > 0 else cls.RIGHT if value < 0 else None

    @classmethod
    def from_label(cls, label: str) -> Direction:
        try:
            return {"left": cls.LEFT, "right": cls.RIGHT}[label]
        except KeyError:
            raise ValueError(f"direction {label!r}: use left or right") from None


#: The ego's behaviours, in the order the prediction and the planner list them.
KEEP, LEFT, RIGHT = "keep", "left", "right"
BEHAVIOURS = (KEEP, LEFT, RIGHT)
#: Behaviour -> lateral direction (0 for keep).
BEHAVIOUR_DIRECTION = {KEEP: 0, LEFT: 1, RIGHT: -1}


def behaviour_of(direction: int) -> str:
    """The behaviour of a signed direction (+1 left, -1 right, 0 keep)."""
    return LEFT if direction > 0 else RIGHT if direction < 0 else KEEP


def label(direction: int) -> str:
    """ "left" / "right" of a non-zero direction."""
    d = Direction.of(direction)
    if d is None:
        raise ValueError("a lane change has a direction: +1 (left) or -1 (right), not 0")
    return d.label


def direction_from_side(vehicle_lane: int, ego_lane: int) -> Direction | None:
    """The lane change a vehicle beside the ego would make towards it: left for a vehicle right of
    the ego's lane (the ramp included), right for one left of it, None in the ego's lane."""
    return Direction.of(ego_lane - vehicle_lane)
