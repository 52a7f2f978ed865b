"""Never hit what the physics lets you avoid: stationary and slow vehicles ahead, real SUMO runs.

Randomised scenes (a stationary or slow vehicle ahead in the ego's lane at 20-120 m, the ego at
10-40 m/s, each neighbour lane free or taken by a car near the ego): wherever braking at the
physical limit (9 m/s^2) from the first tick on stops short of the obstacle, neither the
automated nor the cooperative ego collides; wherever SUMO's own driver (``reactive``) avoids a
collision, so does ``automated``. The scenes are drawn by hypothesis with a fixed seed
(``derandomize``), so every run of the suite drives the same ones.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coop_sim.cosim.runs import run_mode
from coop_sim.scenario import loader as scenario

#: The ego's physical braking limit (SUMO's emergencyDecel of a car) and the first controller tick.
LIMIT_MPS2 = 9.0
FIRST_TICK_S = 0.1
EGO_LENGTH_M = 4.8


def scene(speed: float, gap: float, obstacle_speed: float, obstacle_type: str, left: float | None, right: float | None) -> dict:
    """The ego in the middle lane at ``speed``; an obstacle ``gap`` m ahead (bumper to bumper) at
    ``obstacle_speed``; a car at the ego's speed ``left``/``right`` m ahead in a neighbour lane (None: free)."""
    length = {"car": 4.5, "truck": 16.5}[obstacle_type]
    actors = [
        {"id": "obstacle", "type": obstacle_type, "lane": 1, "rel_s_m": gap + 0.5 * (EGO_LENGTH_M + length),
         "speed_mps": obstacle_speed, "desired_speed_mps": obstacle_speed},
    ]  # fmt: skip
    for name, lane, rel in (("left", 2, left), ("right", 0, right)):
        if rel is not None:
            actors.append({"id": name, "type": "car", "lane": lane, "rel_s_m": rel, "speed_mps": speed, "desired_speed_mps": speed})
    return {
        "name": "obstacle_scene", "network": "highway3", "duration_s": 14.0,
        "ego": {"lane": 1, "s_m": 700.0, "speed_mps": speed, "desired_speed_mps": max(speed, 10.0)},
        "actors": actors,
    }  # fmt: skip


def stops_short(speed: float, gap: float, obstacle_speed: float) -> bool:
    """Braking at the limit from the first tick on brings the ego down to the obstacle's speed
    before the gap is gone (the obstacle at a constant speed)."""
    dv = speed - obstacle_speed
    return dv <= 0.0 or dv * FIRST_TICK_S + dv * dv / (2.0 * LIMIT_MPS2) < gap


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    speed=st.floats(10.0, 40.0),
    gap=st.floats(20.0, 120.0),
    obstacle_speed=st.sampled_from([0.0, 0.0, 3.0, 8.0]),
    obstacle_type=st.sampled_from(["car", "truck"]),
    left=st.one_of(st.none(), st.floats(-8.0, 8.0)),
    right=st.one_of(st.none(), st.floats(-8.0, 8.0)),
)
def test_the_ego_never_hits_what_braking_at_the_limit_or_sumos_driver_avoids(
    speed, gap, obstacle_speed, obstacle_type, left, right
) -> None:
    sc = scenario.from_dict(scene(speed, gap, obstacle_speed, obstacle_type, left, right))
    automated = run_mode(sc, "automated").summary["collisions"]
    if stops_short(speed, gap, obstacle_speed):
        assert automated == 0, "braking at the limit from the first tick stops short: automated must not collide"
        assert run_mode(sc, "cooperative").summary["collisions"] == 0, "nor cooperative"
    if run_mode(sc, "reactive").summary["collisions"] == 0:
        assert automated == 0, "SUMO's own driver avoids it: automated must too"


@pytest.mark.parametrize("name", ["o1_stopped_car", "o2_broken_truck", "o3_queue_tail"])
def test_the_obstacle_familys_nominal_scenes_are_driven_without_hitting_anything(name: str) -> None:
    """The obstacle scenarios' nominal scenes are all avoidable: neither the automated nor the
    cooperative ego runs into anything (a collision whose first vehicle is the ego). A follower
    that runs into the ego is SUMO's driver's collision; ``docs/OBSTACLES.md`` counts those apart."""
    sc = scenario.load(name)
    for mode in ("automated", "cooperative"):
        events = run_mode(sc, mode).recorder.events
        hits = [
            o
            for k, v, o in zip(events["kind"], events["vehicle_id"], events["other_vehicle_id"], strict=True)
            if k == "collision" and v == "ego"
        ]
        assert hits == [], f"{mode}: the ego hit {hits}"
