"""The bridges' clock-offset estimators (``human/clocks.py``): one way (least delay) and round trip."""

from __future__ import annotations

import random

import pytest

from coop_sim.human.clocks import ClockMap, OneWayOffset, RoundTripOffset, SimClock

TRUE_US = 4_000_000  # the sender's clock is 4 s ahead of the receiver's


def test_one_way_takes_the_least_delayed_message_of_the_window() -> None:
    est = OneWayOffset(window_s=1.0, stale_s=2.0)
    rng = random.Random(3)
    delays = [rng.randint(200, 5000) for _ in range(20)]
    for i, d in enumerate(delays):
        sent = 1_000_000 + i * 50_000 + TRUE_US
        est.observe(sent, sent - TRUE_US + d, now_s=i * 0.05)
    assert est.offset_us(now_s=1.0) == TRUE_US - min(delays)


def test_one_way_forgets_messages_older_than_the_window_and_starts_over_on_a_jump() -> None:
    est = OneWayOffset(window_s=1.0, stale_s=2.0)
    est.observe(TRUE_US + 10, 10, now_s=0.0)  # no delay: the best, until it leaves the window
    est.observe(TRUE_US + 1_000_000, 1_000_000 + 3000, now_s=0.5)
    assert est.offset_us(now_s=0.5) == TRUE_US
    est.observe(TRUE_US + 1_600_000, 1_600_000 + 2000, now_s=1.1)
    assert est.offset_us(now_s=1.1) == TRUE_US - 2000
    est.observe(100, 2_000_000, now_s=1.2)  # the sender's clock went back (a new run)
    assert est.offset_us(now_s=1.2) == 100 - 2_000_000


def test_one_way_is_unknown_before_a_message_and_once_the_messages_stop() -> None:
    est = OneWayOffset(window_s=1.0, stale_s=2.0)
    assert est.offset_us(now_s=0.0) is None
    est.observe(TRUE_US, 0, now_s=10.0)
    assert est.offset_us(now_s=11.9) == TRUE_US
    assert est.offset_us(now_s=12.1) is None


def test_one_way_by_count_keeps_the_last_messages_only() -> None:
    est = OneWayOffset(window_s=None, keep=3, jump_us=None)
    for i, d in enumerate((0, 900, 800, 700)):
        est.observe(TRUE_US + i, i + d, now_s=float(i))
    assert est.offset_us() == TRUE_US - 700  # the undelayed first one fell out


def test_round_trip_takes_the_exchange_of_least_round_trip() -> None:
    est = RoundTripOffset(keep=8)
    assert est.best() is None
    theirs_behind_us = 250_000  # their clock = ours - 0.25 s
    # (sent, delay out, delay back) in us; the answer's time is their clock when they answered
    for sent, out, back in ((0, 9000, 1000), (100_000, 300, 400), (200_000, 20_000, 100)):
        their = sent + out - theirs_behind_us
        est.exchange(sent, their, sent + out + back)
    offset, rtt = est.best()  # type: ignore[misc]
    assert rtt == 700 and abs(offset - theirs_behind_us) <= rtt // 2


def test_round_trip_drops_impossible_and_stale_exchanges() -> None:
    est = RoundTripOffset(keep=2, max_rtt_us=5_000_000)
    est.exchange(1000, 0, 900)  # answered before it was asked
    est.exchange(0, 0, 6_000_000)  # a round trip of 6 s
    assert est.best() is None
    for sent, rtt in ((0, 100), (10, 5000), (20, 6000)):
        est.exchange(sent, sent, sent + rtt)
    assert est.best() is not None and est.best()[1] == 5000  # type: ignore[index]  # the 100 us one left the last two


# ---------------------------------------------------------------------------- the simulation clock's fit


def clock_messages(est: SimClock, *, speed: float, n: int, t0_us: int = 0, wall0_us: int = 50_000_000, seed: int = 5) -> list[int]:
    """``n`` clock messages, one per 0.1 s step of simulation time at ``speed`` x real time, each
    received 0.2-5 ms late (one in five 40 ms late: a loaded machine); the delays."""
    rng = random.Random(seed)
    delays = []
    for i in range(n):
        sim_us = t0_us + i * 100_000
        wall_us = wall0_us + round(i * 100_000 / speed)
        d = 40_000 if rng.random() < 0.2 else rng.randint(200, 5000)
        delays.append(d)
        est.observe(sim_us, wall_us + d, now_s=(wall_us + d) * 1e-6)
    return delays


@pytest.mark.parametrize("speed", [0.25, 1.0, 3.0])
def test_sim_clock_maps_a_receivers_time_at_the_services_speed(speed: float) -> None:
    est = SimClock()
    clock_messages(est, speed=speed, n=30)
    assert est.rate() == pytest.approx(speed, rel=0.02)
    # 0.3 s of wall time after the last step began: the simulation is 0.3 * speed s further on
    last_wall_us = 50_000_000 + round(29 * 100_000 / speed)
    at = last_wall_us + 300_000
    assert abs(est.to_sim_us(at, now_s=at * 1e-6) - (2_900_000 + round(300_000 * speed))) < 6000  # type: ignore[operator]


def test_sim_clock_is_unknown_until_it_has_a_rate_and_once_the_messages_stop() -> None:
    est = SimClock(stale_s=2.0)
    assert est.to_sim_us(0) is None and est.rate() is None
    est.observe(0, 10_000_000, now_s=10.0)
    assert est.to_sim_us(10_000_000, now_s=10.0) is None, "one message gives no rate"
    est.observe(100_000, 10_400_000, now_s=10.4)  # 0.25 x real time: 0.4 s apart
    assert est.rate(now_s=10.4) == pytest.approx(0.25)
    assert est.to_sim_us(10_800_000, now_s=11.0) == 200_000
    assert est.to_sim_us(10_800_000, now_s=12.5) is None, "2 s without a message"
    slow = SimClock(stale_s=2.0)  # 0.01 x real time: a message every 10 s, not stale between them
    slow.observe(0, 0, now_s=0.0)
    slow.observe(100_000, 10_000_000, now_s=10.0)
    assert slow.to_sim_us(15_000_000, now_s=15.0) == 150_000
    assert slow.to_sim_us(45_000_000, now_s=45.0) is None


def test_sim_clock_takes_messages_taken_in_together_at_their_least_delay() -> None:
    """A loaded bridge drains its queue of clock messages at once: all stamped with one receipt time."""
    est = SimClock()
    rng = random.Random(9)
    received = 0
    for i in range(40):  # 0.5 x real time, drained in bunches of one to four
        sent, arrives = i * 100_000, 20_000_000 + i * 200_000 + rng.randint(200, 3000)
        if arrives > received:
            received = arrives + rng.choice((0, 0, 150_000, 350_000, 600_000))  # the bridge's loop gets to it late
        est.observe(sent, received, now_s=received * 1e-6)
    assert est.rate() == pytest.approx(0.5, rel=0.02)


def test_sim_clock_starts_over_on_a_new_run_and_when_the_pace_is_re_based() -> None:
    est = SimClock()
    clock_messages(est, speed=0.25, n=10)
    for k in range(4):  # the simulation clock went back: a new run, at real time
        est.observe(k * 100_000, 60_000_000 + k * 100_000, now_s=60.0 + k * 0.1)
    assert est.rate() == pytest.approx(1.0) and est.to_sim_us(60_400_000) == 400_000
    for k in range(4):  # the step came 2.6 s late, 2.6 s off the line: the pace was re-based
        est.observe(400_000 + k * 100_000, 63_000_000 + k * 100_000, now_s=63.0 + k * 0.1)
    assert est.to_sim_us(63_400_000) == 800_000


def test_the_service_maps_a_message_without_an_offset_along_its_sources_published_rate() -> None:
    clocks = ClockMap(tolerance_s=0.5, log=lambda line: None)
    # the page's clock: 10 s of page time -> simulation time 2.0 s, the simulation at 0.25 x real time
    assert clocks.note_offset({"source": "pointer", "offset_us": 2_000_000 - 10_000_000, "rate": 0.25, "device_time_us": 10_000_000})
    m = clocks.to_sim("gaze", {"source": "pointer", "device_time_us": 12_000_000}, now_s=2.5)
    assert m is not None and m["sim_time_us"] == 2_500_000  # 2 s of page time later: 0.5 s of simulation time
    assert clocks.note_offset({"source": "old", "offset_us": 1_000_000})  # no rate: the offset alone, as before
    assert clocks.to_sim("gaze", {"source": "old", "device_time_us": 1_500_000}, now_s=2.5)["sim_time_us"] == 2_500_000
