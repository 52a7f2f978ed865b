"""The planners a run can choose, by name, each with a one-line summary and its parameters.

A run names its planner (``[planner]`` in a scenario, sweep or study file, ``--planner NAME``,
``--set planner.<param>=value``) and records the name and the parameters beside its results
(:meth:`PlannerChoice.params_json`), so a dataset compares planners with a ``GROUP BY``.

A planner's parameters are the fields of its parameter dataclass, a nested dataclass's fields by
dotted name (``least_risk.decel_mps2``); numbers, true/false and strings can be set. Adding a
planner is one new module (a class that implements
:class:`~coop_sim.planning.interface.TrajectoryPlanner`) and one :func:`register` line below. A
planner that is another one with some parameters switched is one line too: the same class and
dataclass, and the parameters it ``fixed`` (a run cannot set those: the name would no longer say
what ran).
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from coop_sim.contracts.errors import PlannerError
from coop_sim.planning.inputs import PlannerConfig
from coop_sim.planning.interface import TrajectoryPlanner
from coop_sim.planning.joint import JointConfig, JointPlanner
from coop_sim.planning.planner import Planner
from coop_sim.planning.solver import Solver
from coop_sim.world.road import Corridor

#: The planner a run uses when it names none.
DEFAULT_PLANNER = "joint"
#: What builds a planner: (corridor, parameters, desired speed in m/s, solver) -> the planner.
PlannerFactory = Callable[[Corridor, Any, float, Solver], TrajectoryPlanner]
#: Parameter values a run can set (a nested dataclass is a group of dotted names, not a value).
_SETTABLE = (bool, int, float, str)


def _flat(obj: Any, prefix: str = "") -> dict[str, Any]:
    """A dataclass instance's fields by dotted name (nested dataclasses expanded)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            out.update(_flat(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def _replaced(obj: Any, values: Mapping[str, Any]) -> Any:
    """``obj`` with the dotted-name ``values`` replaced (nested dataclasses rebuilt)."""
    here: dict[str, Any] = {}
    below: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        head, _, rest = key.partition(".")
        if rest:
            below.setdefault(head, {})[rest] = value
        else:
            here[head] = value
    for head, sub in below.items():
        here[head] = _replaced(getattr(obj, head), sub)
    return dataclasses.replace(obj, **here)


def flatten_table(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A (TOML) table of parameters, nested tables included, by dotted name."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            out.update(flatten_table(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _checked(where: str, value: Any, default: Any) -> Any:
    """``value`` as the type of ``default`` (an integer is a float where a float is expected)."""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise PlannerError(f"{where}: expected true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise PlannerError(f"{where}: expected a whole number, got {value!r}")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise PlannerError(f"{where}: expected a finite number, got {value!r}")
        return float(value)
    if not isinstance(value, str):
        raise PlannerError(f"{where}: expected a string in quotes, got {value!r}")
    return value


@dataclass(frozen=True, slots=True)
class PlannerEntry:
    """A registered planner: its name, a one-line summary, what builds it and its parameter dataclass."""

    name: str
    summary: str
    make: PlannerFactory
    config: type
    """The parameter dataclass (frozen; every field has a default)."""
    fixed: tuple[tuple[str, Any], ...] = ()
    """Parameters (dotted names) this planner sets and a run cannot."""

    def defaults(self) -> Any:
        """The parameters a run gets when it sets none."""
        return _replaced(self.config(), dict(self.fixed))

    def parameters(self) -> dict[str, Any]:
        """The parameters a run can set, by dotted name, with their defaults."""
        fixed = dict(self.fixed)
        return {k: v for k, v in _flat(self.defaults()).items() if k not in fixed and isinstance(v, _SETTABLE)}

    def configure(self, values: Mapping[str, Any]) -> Any:
        """The parameter dataclass with ``values`` (dotted names) set; a bad name or value is a
        :class:`PlannerError` naming the field and what is allowed."""
        known = self.parameters()
        fixed = dict(self.fixed)
        checked: dict[str, Any] = {}
        for key, value in values.items():
            where = f"planner.{key}"
            if key in fixed:
                raise PlannerError(f"{where}: planner {self.name!r} fixes it at {fixed[key]!r}; leave it out, or choose another planner")
            if key not in known:
                close = difflib.get_close_matches(key, list(known), n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise PlannerError(f"{where}: planner {self.name!r} has no such parameter; {hint}its parameters: {', '.join(known)}")
            checked[key] = _checked(where, value, known[key])
        try:
            return _replaced(self.defaults(), checked)
        except (ValueError, TypeError) as exc:
            raise PlannerError(f"planner {self.name!r}: {exc}") from None


_PLANNERS: dict[str, PlannerEntry] = {}


def register(name: str, summary: str, make: PlannerFactory, config: type, fixed: Mapping[str, Any] | None = None) -> PlannerEntry:
    """Make a planner choosable by ``name``: ``make(corridor, config, desired_speed_mps, solver)``
    builds it, ``config`` is its parameter dataclass, ``fixed`` the parameters (dotted names) it sets."""
    if name in _PLANNERS:
        raise ValueError(f"planner {name!r} is registered already")
    entry = PlannerEntry(name, summary, make, config, tuple(sorted((fixed or {}).items())))
    entry.configure({})  # a fixed parameter that does not exist fails here, at registration
    _PLANNERS[name] = entry
    return entry


def planner_names() -> tuple[str, ...]:
    return tuple(_PLANNERS)


def entry(name: str) -> PlannerEntry:
    """The planner registered as ``name``; an unknown name names the valid ones."""
    if name not in _PLANNERS:
        close = difflib.get_close_matches(name, list(_PLANNERS), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise PlannerError(f"planner {name!r} is not known; {hint}use one of {', '.join(_PLANNERS)} (coop-sim list planners)")
    return _PLANNERS[name]


@dataclass(frozen=True, slots=True, kw_only=True)
class PlannerChoice:
    """A run's planner: its registered name and its parameters (an instance of its dataclass)."""

    name: str = DEFAULT_PLANNER
    config: Any = field(default_factory=JointConfig)

    def params(self) -> dict[str, Any]:
        """Every parameter by dotted name (fixed ones included): what the run recorded."""
        return _flat(self.config)

    def params_json(self) -> str:
        """:meth:`params` as canonical JSON (sorted keys, no spaces): equal parameters, equal text."""
        return json.dumps(self.params(), sort_keys=True, separators=(",", ":"), default=str)

    def build(self, corridor: Corridor, desired_speed_mps: float, solver: Solver) -> TrajectoryPlanner:
        return entry(self.name).make(corridor, self.config, desired_speed_mps, solver)


def choose(name: str = DEFAULT_PLANNER, values: Mapping[str, Any] | None = None) -> PlannerChoice:
    """The planner ``name`` with ``values`` (a table of parameters, nested or by dotted name) set."""
    found = entry(name)
    return PlannerChoice(name=name, config=found.configure(flatten_table(values or {})))


def planner_from_table(table: Any) -> PlannerChoice:
    """A ``[planner]`` table: ``name`` (default :data:`DEFAULT_PLANNER`) and the planner's parameters."""
    if not isinstance(table, Mapping):
        raise PlannerError(f'planner: expected a table (name = "..." and parameters), got {table!r}')
    name = table.get("name", DEFAULT_PLANNER)
    if not isinstance(name, str):
        raise PlannerError(f"planner.name: expected a string in quotes, got {name!r}; use one of {', '.join(_PLANNERS)}")
    return choose(name, {k: v for k, v in table.items() if k != "name"})


# The planners, one line each (a planner's module and its line here are all it takes to add one).
LONGITUDINAL_SUMMARY = "today's planner: a longitudinal contingency QP per lane-change candidate, lane changes a fixed quintic"
register("longitudinal", LONGITUDINAL_SUMMARY, Planner, PlannerConfig)
JOINT_SUMMARY = (
    "the paper's planner: acceleration and lateral position optimised together, lateral and longitudinal QPs iterated to agreement"
)
register("joint", JOINT_SUMMARY, JointPlanner, JointConfig)
