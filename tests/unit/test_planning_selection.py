"""Behaviour selection with commitment: hand-built candidate results."""

from __future__ import annotations

import pytest

from coop_sim.planning.lateral import Candidate, LateralPlan
from coop_sim.planning.selection import FAILED_COST, CandidateResult, select_behaviour

HYST = 10.0


def result(name: str, cost: float, ok: bool = True) -> CandidateResult:
    kind = {"keep": "keep", "abort": "abort"}.get(name, "change")
    to_lane = {"change_left": 2, "change_right": 0}.get(name, 1)
    lat = LateralPlan(kind=kind, origin_lane=1, to_lane=to_lane, from_d_m=3.5, move_start_t_s=3.0, duration_s=4.0, decided_t_s=0.0)
    cand = Candidate(name=name, lateral=lat, new_lane_change=name.startswith("change"))
    return CandidateResult(candidate=cand, expected_cost=cost, results=(), ok=ok)


def name_of(chosen: CandidateResult | None) -> str | None:
    return None if chosen is None else chosen.candidate.name


@pytest.mark.parametrize("committed", ["keep", "continue"])
def test_the_committed_behaviour_stays_when_another_is_only_a_little_cheaper(committed: str) -> None:
    results = [result(committed, 100.0), result("change_left", 100.0 - 0.5 * HYST), result("change_right", 100.0 - 0.9 * HYST)]
    assert name_of(select_behaviour(results, HYST)) == committed


def test_a_much_cheaper_behaviour_replaces_the_committed_one() -> None:
    results = [result("keep", 100.0), result("change_left", 100.0 - 2.0 * HYST), result("change_right", 100.0 - 1.5 * HYST)]
    assert name_of(select_behaviour(results, HYST)) == "change_left", "the cheapest of those that beat the margin"


def test_the_committed_behaviour_wins_when_it_is_cheapest() -> None:
    results = [result("change_left", 120.0), result("keep", 100.0), result("change_right", 130.0)]
    assert name_of(select_behaviour(results, HYST)) == "keep"


def test_without_hysteresis_the_cheapest_wins() -> None:
    results = [result("keep", 100.0), result("change_left", 99.0)]
    assert name_of(select_behaviour(results, 0.0)) == "change_left"


def test_an_infeasible_candidate_is_never_chosen_however_cheap() -> None:
    results = [result("keep", 100.0), result("change_left", 1.0, ok=False), result("change_right", 95.0)]
    assert name_of(select_behaviour(results, HYST)) == "keep"
    # with a failed committed behaviour the best feasible one is taken, hysteresis or not
    results = [result("continue", 1.0, ok=False), result("abort", FAILED_COST / 2)]
    assert name_of(select_behaviour(results, HYST)) == "abort"


def test_without_a_committed_behaviour_the_cheapest_feasible_wins() -> None:
    results = [result("change_left", 50.0), result("change_right", 45.0), result("abort", 40.0, ok=False)]
    assert name_of(select_behaviour(results, HYST)) == "change_right"


def test_when_every_candidate_failed_nothing_is_chosen() -> None:
    results = [result("keep", FAILED_COST, ok=False), result("change_left", FAILED_COST + 15.0, ok=False)]
    assert select_behaviour(results, HYST) is None
    assert select_behaviour([], HYST) is None
