"""Human injections: "that vehicle will change lanes", P = 1 in that direction until released."""

from __future__ import annotations

from dataclasses import dataclass, field

from coop_sim.perception.tracker import Track
from coop_sim.prediction.motifs import LATERAL_SPEED_MPS, SETTLED_LAT_SPEED_MPS
from coop_sim.world.types import VehicleState


@dataclass(slots=True)
class Injection:
    vehicle_id: str
    direction: int
    t_s: float
    origin_lane: int
    redundant: bool


@dataclass(slots=True)
class Injections:
    """Human-injected lane changes: P = 1 in the given direction until released."""

    active: dict[str, Injection] = field(default_factory=dict)

    def inject(self, vehicle_id: str, direction: int, t_s: float, origin_lane: int, redundant: bool) -> Injection:
        if direction not in (-1, 1):
            raise ValueError(f"direction must be +1 (left) or -1 (right), got {direction}")
        inj = Injection(vehicle_id, direction, t_s, origin_lane, redundant)
        self.active[vehicle_id] = inj
        return inj

    def cancel(self, vehicle_id: str) -> Injection | None:
        """A second press on the same vehicle: the driver takes the injection back."""
        return self.active.pop(vehicle_id, None)

    @staticmethod
    def arrived(inj: Injection, tr: Track) -> bool:
        """The vehicle is in the lane the injection said it would change to (it may still settle)."""
        return tr.lane == inj.origin_lane + inj.direction

    def release_due(
        self,
        t_s: float,
        tracks: dict[str, Track],
        ego: VehicleState,
        *,
        relevance_range_m: float,
        timeout_s: float | None = None,
        release_when_contradicted: bool = False,
    ) -> list[tuple[Injection, str]]:
        """Injections that end now, with the reason. As the paper has it, an injection holds until the
        vehicle has finished its lane change (``done``: in the target lane and settled there) or the
        scene changed (``overtaken``, ``irrelevant``: out of range, ``gone``). Options: a ``timeout``
        (``timeout_s``) for a driver who was wrong about a vehicle that never moves, and
        ``contradicted`` (``release_when_contradicted``) for a vehicle seen moving the other way."""
        out = []
        for vid, inj in list(self.active.items()):
            tr = tracks.get(vid)
            reason = None
            if tr is None:
                reason = "gone"
            elif self.arrived(inj, tr) and abs(tr.lat_speed_mps) < SETTLED_LAT_SPEED_MPS:
                reason = "done"
            elif release_when_contradicted and tr.lat_speed_mps * inj.direction < -LATERAL_SPEED_MPS:
                reason = "contradicted"
            elif tr.front_s_m < ego.s_m - 0.5 * ego.length_m:
                reason = "overtaken"
            elif abs(tr.s_m - ego.s_m) > relevance_range_m:
                reason = "irrelevant"
            elif timeout_s is not None and t_s - inj.t_s >= timeout_s:
                reason = "timeout"
            if reason is not None:
                del self.active[vid]
                out.append((inj, reason))
        return out
