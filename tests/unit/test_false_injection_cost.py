"""The false-injection cost reader's logic on hand-made runs: pairing, lane changes for nothing,
time lost, the least gap between bodies, and the reading's figures rendered from the same rows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coop_sim.evaluation import docs
from coop_sim.evaluation.false_injection_cost import (
    BLOCK,
    STYLES_SWEEP,
    SWEEP,
    group_of,
    least_gap_m,
    reading,
    table,
    time_lost_s,
    unmatched_lane_changes,
)


def track(*legs: tuple[float, float], dt: float = 0.1) -> tuple[list[float], list[float]]:
    """The ego's (t_s, s_m) driving each (duration s, speed m/s) leg in turn."""
    t, s = [0.0], [0.0]
    for duration, speed in legs:
        for _ in range(round(duration / dt)):
            t.append(t[-1] + dt)
            s.append(s[-1] + speed * dt)
    return t, s


def run(group: tuple[str, ...], seed: int, *, family: str = "s2b_busy_left", **extra) -> dict:
    t, s = track((10.0, 30.0))
    base = {
        "family": family, "seed": seed, "group": group, "t_s": t, "s_m": s, "lane_changes": [], "least_gap_m": 30.0,
        "emergency": 0, "pressed": None if group == ("base",) else "truck", "press_t_s": math.nan, "peak": 0.0, "imposed": 0.0,
        "mean_speed": 30.0, "lead": math.nan, "collisions": 0,
    }  # fmt: skip
    return {**base, **extra}


def cells(text: str, label: str) -> list[str]:
    line = next(ln for ln in text.splitlines() if f"| {label} |" in ln)
    return [c.strip() for c in line.split("|")[1:-1]]


def test_a_lane_change_counts_only_if_the_run_without_did_not_make_it() -> None:
    assert unmatched_lane_changes(["left"], ["left"]) == 0, "the same change made later is not for nothing"
    assert unmatched_lane_changes(["left", "right"], ["left"]) == 1
    assert unmatched_lane_changes(["left", "left"], []) == 2
    assert unmatched_lane_changes([], ["left"]) == 0


def test_time_lost_is_the_extra_time_to_cover_the_pairs_distance() -> None:
    base = track((10.0, 30.0))  # 300 m in 10 s
    assert time_lost_s(*base, *base) == pytest.approx(0.0)
    slowed = track((5.0, 30.0), (5.0, 20.0))  # 250 m at the end, 50 m to go at 20 m/s
    assert time_lost_s(*slowed, *base) == pytest.approx(2.5, abs=1e-6)
    slow_pair = track((10.0, 20.0))  # the pair covered 200 m: this run was there at 6.67 s
    assert time_lost_s(*base, *slow_pair) == pytest.approx(-10.0 / 3.0, abs=1e-6)
    stopped = track((5.0, 30.0), (5.0, 0.0))
    assert math.isnan(time_lost_s(*stopped, *base)), "no speed left to extrapolate with"


def vehicles(*bodies: tuple[str, float, float], steps: int = 1) -> dict:
    """Vehicle rows (id, s, d), each at rest along the road, 4.5 m x 1.8 m, for ``steps`` steps."""
    rows = [(st, vid, s, d) for st in range(steps) for vid, s, d in bodies]
    return {
        "step": [r[0] for r in rows], "t_s": [0.1 * r[0] for r in rows], "vehicle_id": [r[1] for r in rows],
        "s_m": [r[2] for r in rows], "d_m": [r[3] for r in rows], "speed_mps": [30.0] * len(rows),
        "length_m": [4.5] * len(rows), "width_m": [1.8] * len(rows),
    }  # fmt: skip


EGO = {"step": [0], "t_s": [0.0], "s_m": [0.0], "d_m": [0.0], "speed_mps": [30.0]}


def test_the_least_gap_is_between_bodies_that_overlap_laterally_ahead_or_behind() -> None:
    # ahead 20 m (centres): 20 - 2.4 - 2.25; behind 10 m: 10 - 4.65; beside in the next lane: no overlap
    gap = least_gap_m(EGO, vehicles(("ahead", 20.0, 0.0), ("behind", -10.0, 0.0), ("beside", 1.0, 3.5)))
    assert gap == pytest.approx(10.0 - 4.65)
    assert math.isnan(least_gap_m(EGO, vehicles(("beside", 1.0, 3.5)))), "no body ever overlapped laterally"
    # half a lane over (1.75 m): the bodies (1.9 m and 1.8 m wide) overlap by 0.1 m: a conflict
    assert least_gap_m(EGO, vehicles(("half", 8.0, 1.75))) == pytest.approx(8.0 - 4.65)
    assert least_gap_m(EGO, vehicles(("level", 1.0, 0.0))) == 0.0, "bodies overlapping along the road too: no gap"


def test_the_least_gap_follows_a_vehicle_across_steps_and_its_heading() -> None:
    ego = {"step": [0, 1], "t_s": [0.0, 0.1], "s_m": [0.0, 3.0], "d_m": [0.0, 0.0], "speed_mps": [30.0, 30.0]}
    veh = vehicles(("mover", 12.0, 2.0), steps=2)
    veh["s_m"], veh["d_m"] = [12.0, 15.0], [2.0, 1.88]  # moving across at 1.2 m/s: its body turned towards the ego
    expected = 12.0 - 2.4 - 0.5 * (4.5 * math.cos(math.atan2(-1.2, 30.0)) + 1.8 * abs(math.sin(math.atan2(-1.2, 30.0))))
    assert least_gap_m(ego, veh) == pytest.approx(expected, abs=1e-6)


def test_a_runs_group_is_read_off_its_sweep_and_its_point() -> None:
    assert group_of({"sweep": SWEEP, "sweep_point": -1}) == ("base",)
    assert group_of({"sweep": SWEEP, "sweep_point": 2, "param_injections": '[{ vehicle = "truck", at_s = 5.0 }]'}) == (
        "press",
        "truck",
        "5",
    )
    assert group_of({"sweep": STYLES_SWEEP, "sweep_point": 0, "param_driver_style": "early"}) == ("style", "early")


def test_a_row_pairs_each_seed_with_its_run_without_and_counts_the_costs() -> None:
    press = ("press", "truck", "1")
    t_slow, s_slow = track((5.0, 30.0), (5.0, 20.0))
    rows = [
        run(("base",), 0, lane_changes=["left"], peak=0.2, imposed=0.0, least_gap_m=40.0),
        run(("base",), 1, peak=0.0, least_gap_m=math.nan),
        run(("base",), 2, peak=2.0),
        # seed 0: the same left change (not for nothing), a change back right (for nothing), 2.5 s lost
        run(press, 0, lane_changes=["left", "right"], t_s=t_slow, s_m=s_slow, mean_speed=25.0, peak=1.5, imposed=2.0, least_gap_m=8.0),
        run(press, 1, lane_changes=["left"], peak=0.1, imposed=0.5, least_gap_m=12.0, emergency=1, lead=4.0),
        run(press, 2, peak=2.5, lead=2.0),
        run(press, 3, peak=9.0),  # no run without for seed 3: left out
        run(("press", "sports_car", "1"), 0, pressed="sports_car", peak=3.4, lead=4.2),
        run(("style", "wrong_vehicle"), 0, pressed="truck", peak=1.0),
        run(("style", "wrong_vehicle"), 1, pressed="sports_car", peak=0.5),
        run(("style", "early"), 0, pressed="sports_car", peak=0.2),
        run(("style", "early"), 1, pressed="sports_car", peak=0.4),
    ]
    text = table(rows)
    lines = text.splitlines()
    assert [ln.split("|")[2].strip() for ln in lines[2:]] == [
        "truck (wrong) at 1 s", "sports_car (right) at 1 s", "style wrong_vehicle", "style early",
    ]  # fmt: skip
    c = cells(text, "truck (wrong) at 1 s")
    assert c[2:5] == ["truck 3", "3", "3.00 [2.50, 3.50] (n = 2)"]
    assert c[5] == "2 (2/3)", "seed 0's change back and seed 1's left change"
    assert c[6] == "0.00 [0.00, 1.25]" and c[7] == "0.00 [0.00, 2.50]"
    assert c[8] == "0.50 [0.25, 1.25]; max 2.00" and c[9] == "0.00 [0.00, 0.00]; max 0.00"
    assert c[10] == "12.00 [10.00, 21.00]; least 8.00" and c[11] == "35.00 [32.50, 37.50] (n = 2); least 30.00"
    assert c[12:14] == ["1.50 [0.80, 2.00]", "0.20 [0.10, 1.10]"]
    assert c[14:17] == ["1/3", "1 (0)", "0"], "seed 0 braked 1.3 m/s^2 more than without"
    assert cells(text, "style wrong_vehicle")[2] == "sports_car 1, truck 1"

    words = reading(rows)
    assert words.startswith("- **s2b_busy_left**, the truck pressed (3 pairs over the press times):")
    for figure in (
        "a lane change the run without it did not make in 2",
        "time lost median 0.00 s (largest 2.50 s)",
        "braking imposed on others of 1 m/s^2 or more in 1 (without: 0)",
        "a smaller least gap to others than without in 2",
        "peak braking median 1.50 m/s^2 against 0.20 without",
        "1 of 1 braking 1 m/s^2 or more above the run without, 1 of them where that run braked at most 0.3 m/s^2 (seed 0 at 1 s)",
        "style wrong_vehicle peak braking median 0.75 m/s^2, early 0.30: the right press brakes less",
    ):
        assert figure in words, (figure, words)


def test_the_reader_is_registered_for_the_docs_writer() -> None:
    block, _ = docs.READERS["false_injections"]
    assert block == BLOCK
    assert np.isfinite(time_lost_s(*track((1.0, 30.0)), *track((1.0, 30.0))))
