"""The resolved scenario: frozen specs of the ego, the actors, their manoeuvres and the rest.

What the loader (:mod:`coop_sim.scenario.loader`) makes of a scenario file after variants and
overrides; every other stage reads a scenario through these types only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from coop_sim.human.selection import SelectionConfig
from coop_sim.human.virtual_driver import DriverSpec
from coop_sim.perception.tracker import SensorConfig
from coop_sim.prediction.predictor import PredictionConfig
from coop_sim.scenario.networks import NetworkInfo

#: Vehicle dimensions (length, width) in metres; must match ``sumo_nets/vtypes.add.xml`` (tested).
VTYPE_DIMENSIONS_M: dict[str, tuple[float, float]] = {
    "ego": (4.8, 1.9),
    "car": (4.5, 1.8),
    "sports_car": (4.4, 1.9),
    "truck": (16.5, 2.55),
    "van": (5.5, 2.0),
}
ACTOR_TYPES = ("car", "sports_car", "truck", "van")
#: SUMO's LC2013 lane-change model parameters a scenario may set, with their ranges (SUMO's
#: documentation, "Lane-Changing Models"): -1 turns lcStrategic's changes off; lcCooperative and
#: lcOvertakeRight are shares; lcImpatience runs from -1 (patient) to 1.
LANE_CHANGE_PARAMETERS: dict[str, tuple[float, float]] = {
    "lcStrategic": (-1.0, 100.0),
    "lcCooperative": (0.0, 1.0),
    "lcSpeedGain": (0.0, 100.0),
    "lcKeepRight": (0.0, 100.0),
    "lcOvertakeRight": (0.0, 1.0),
    "lcAssertive": (0.01, 100.0),
    "lcImpatience": (-1.0, 1.0),
    "lcTimeToImpatience": (0.0, 3600.0),
    "lcSpeedGainLookahead": (0.0, 100.0),
    "lcLookaheadLeft": (0.01, 100.0),
}
ACTIONS = ("change_left", "change_right")
#: Trigger kind -> its threshold parameter (``time`` fires when the time reaches it, the others when
#: their measure is at or below it; see :meth:`Trigger.fires`).
TRIGGER_THRESHOLDS: dict[str, str] = {
    "time": "at_s",
    "gap_to_ego": "max_gap_m",
    "ttc_to_leader": "max_ttc_s",
    "distance_to_leader": "max_gap_m",
    "distance_to_lane_end": "max_distance_m",
    "gap_acceptable": "min_gap_s",
}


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
    lane_change_model: tuple[tuple[str, float], ...] = ()
    """SUMO lane-change model (LC2013) parameters of the actor (``lcAssertive`` ...), as given."""
    min_gap_m: float | None = None
    """The gap the actor keeps to its leader standing (SUMO's ``minGap``); None: its type's."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Trigger:
    kind: str
    threshold: float
    """Value of the kind's threshold parameter (see ``TRIGGER_THRESHOLDS``)."""
    not_before_s: float

    def fires(self, measure: float) -> bool:
        """``time`` fires once the simulation time reaches ``at_s``, ``gap_acceptable`` once the gap
        on the target lane is at least ``min_gap_s``; every other kind once its measure (a distance,
        a gap, a time to collision) is at or below its threshold."""
        if self.kind in ("time", "gap_acceptable"):
            return measure >= self.threshold - 1e-9
        return measure <= self.threshold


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
    forced: str | None = None
    """Why the change is forced (SUMO's lane-change mode 0 and ``changeLane`` at the trigger,
    whatever the gaps); None: the trigger only changes the actor's wishes (``desired_speed_mps``,
    ``lane_change_model``) and SUMO's lane-change model decides whether and when it changes."""
    lane_change_model: tuple[tuple[str, float], ...] = ()
    """Lane-change model parameters set at the trigger (the actor's new eagerness)."""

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
class PlannerSpec:
    """A scenario's ``[planner]`` as data: the planner's name and the parameters the file sets (the
    loader checks both against the registry; :func:`coop_sim.planning.registry.choice_of` builds
    the planner's parameters from it). Plain data, so what reads scenarios (the results too) does
    not depend on the planners."""

    name: str = ""
    """The registered name; empty: the default planner."""
    values: tuple[tuple[str, Any], ...] = ()
    """The parameters set, by dotted name (sorted)."""
    params_json: str = ""
    """Every parameter of the planner as run, canonical JSON (what a run records); empty: the
    default planner's defaults, not yet resolved."""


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
    selection: SelectionConfig
    """How a press selects the vehicle looked at (``[selection]``; default: Eq. (2) as written)."""
    injections: tuple[InjectionSpec, ...]
    driver: DriverSpec
    """The virtual participant of cooperative runs (``[driver]``; defaults where it is missing)."""
    planner: PlannerSpec = field(default_factory=lambda: PlannerSpec())
    """The ego's planner in automated and cooperative runs (``[planner]``: ``name`` and its
    parameters; default: :data:`~coop_sim.planning.registry.DEFAULT_PLANNER` as registered)."""
    variant_values: dict[str, Any]
    overrides: tuple[str, ...] = ()
    """The ``--set key=value`` overrides applied (a committed gaze session belongs to the file as it is)."""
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
