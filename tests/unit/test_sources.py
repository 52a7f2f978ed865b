"""The driver's input sources over the in-memory bus, and the replay bridge's logic."""

from __future__ import annotations

import json
from typing import Any

import pytest

from coop_sim.contracts.errors import PeerError
from coop_sim.human.messages import ButtonPress, GazeSample, button_message, gaze_message
from coop_sim.human.replay_bridge import replay
from coop_sim.human.session import Session
from coop_sim.human.sources import BusSource, ReplaySource
from coop_sim.human.stage import HumanStage
from coop_sim.transport.memory import MemoryBridgeBus, MemoryServiceBus
from tests.unit.builders import HIGHWAY, snapshot, vehicle


def gaze(seq: int, t_s: float) -> tuple[str, dict[str, Any]]:
    return "gaze", gaze_message(GazeSample(seq=seq, t_s=t_s, panel="centre", x_px=960.0, y_px=540.0, valid=True))


def button(seq: int, t_s: float) -> tuple[str, dict[str, Any]]:
    return "button", button_message(ButtonPress(seq=seq, t_s=t_s))


#: gaze at 60 Hz from 0 to 0.5 s and a press at 0.25 s
SESSION = Session(
    scenario="test",
    description="hand-made",
    messages=tuple(sorted([*(gaze(i, i / 60) for i in range(31)), button(0, 0.25)], key=lambda m: m[1]["device_time_us"])),
)


def device_times(items) -> list[int]:
    return [json.loads(p)["device_time_us"] if isinstance(p, bytes) else p["device_time_us"] for _, p in items]


class EyeTracker:
    """A bridge on the memory bus that, on each clock, publishes what its device recorded up to then
    and (lockstep) says so."""

    def __init__(self, bus: MemoryServiceBus, session: Session, name: str = "eye", sync: bool = True) -> None:
        self.messages = list(session.messages)
        self.sync = sync
        self.clocks: list[int] = []
        self.bridge = bus.connect_bridge(name, on_clock=self.on_clock)

    def on_clock(self, t_us: int) -> None:
        self.clocks.append(t_us)
        while self.messages and self.messages[0][1]["device_time_us"] <= t_us:
            self.bridge.publish(*self.messages.pop(0))
        if self.sync:
            self.bridge.sync(t_us)


# --------------------------------------------------------------------------- BusSource


def test_a_lockstep_poll_returns_what_the_bridge_published_up_to_the_clock() -> None:
    bus = MemoryServiceBus()
    eye = EyeTracker(bus, SESSION)
    source = BusSource(bus, lockstep=True)
    assert source.online()
    first = source.poll(0.1)
    assert eye.clocks == [100_000], "the service's clock, in microseconds"
    assert device_times(first) == [round(i / 60 * 1e6) for i in range(7)], "gaze up to 0.1 s (6/60 s)"
    assert all(p["source"] == "eye" for _, p in first), "decoded by the bus, stamped with the bridge that sent them"
    second = source.poll(0.3)
    assert [t for t, _ in second].count("button") == 1
    assert all(100_000 < t <= 300_000 for t in device_times(second))
    assert bus.synced_us == 300_000
    assert source.poll(0.3) == [], "nothing new at the same time"


def test_presence_changes_come_out_once_as_online_and_name() -> None:
    bus = MemoryServiceBus()
    eye = EyeTracker(bus, SESSION)
    source = BusSource(bus)
    assert source.presence_changes() == [(True, "bridge/eye")]
    assert source.presence_changes() == []
    source.poll(0.1)
    eye.bridge.close()
    assert not source.online()
    assert source.presence_changes() == [(False, "bridge/eye")]
    assert source.presence_changes() == []


def test_changes_noted_during_a_poll_are_not_lost() -> None:
    bus = MemoryServiceBus()
    EyeTracker(bus, SESSION)
    source = BusSource(bus)
    source.poll(0.1)  # takes the bus's presence change
    assert source.presence_changes() == [(True, "bridge/eye")]


def test_with_the_bridge_offline_no_clock_is_published_and_nothing_comes() -> None:
    bus = MemoryServiceBus()
    eye = EyeTracker(bus, SESSION)
    source = BusSource(bus, lockstep=True)
    assert source.poll(0.1) != []
    assert source.presence_changes() == [(True, "bridge/eye")]
    eye.bridge.close()
    assert source.poll(0.2) == [] and source.poll(0.3) == []
    assert bus.clock_us == [100_000], "no clock for a bridge that is gone"
    assert eye.clocks == [100_000]
    # it comes back: the next poll picks up where the device is
    eye.bridge = bus.connect_bridge("eye", on_clock=eye.on_clock)
    back = source.poll(0.4)
    assert device_times(back) and all(100_000 < t <= 400_000 for t in device_times(back))
    assert source.presence_changes() == [(False, "bridge/eye"), (True, "bridge/eye")]


def test_live_polls_take_what_has_arrived_without_a_sync() -> None:
    bus = MemoryServiceBus()
    EyeTracker(bus, SESSION, sync=False)
    source = BusSource(bus, lockstep=False)
    assert device_times(source.poll(0.05)) == [round(i / 60 * 1e6) for i in range(4)]
    assert bus.synced_us == -1


def test_feedback_goes_to_the_bus() -> None:
    bus = MemoryServiceBus()
    source = BusSource(bus)
    source.publish_feedback({"t_s": 1.0, "selected": None, "reason": "no valid gaze"})
    assert bus.feedback == [{"t_s": 1.0, "selected": None, "reason": "no valid gaze"}]


def test_the_human_stage_takes_in_bus_input_and_reports_presence_as_events() -> None:
    bus = MemoryServiceBus()
    eye = EyeTracker(bus, SESSION)
    stage = HumanStage(HIGHWAY, BusSource(bus))
    ego = vehicle("ego", 300.0, 1, 28.0)
    stage.drain(snapshot(0.3, ego, step=3))
    assert stage.input.stats.gaze == 19 and stage.input.stats.malformed == 0, "gaze at 0..18/60 s"
    assert [p.t_s for p in stage.input.presses] == [pytest.approx(0.25)]
    assert [(e.kind, e.detail) for e in stage.take_events()] == [("bridge_online", "bridge/eye")]
    eye.bridge.close()
    stage.drain(snapshot(0.4, ego, step=4))
    assert [(e.kind, e.t_s) for e in stage.take_events()] == [("bridge_offline", 0.4)]
    assert stage.take_events() == []


def test_a_replay_source_delivers_each_message_once_in_lockstep() -> None:
    source = ReplaySource(SESSION)
    assert device_times(source.poll(0.1)) == [round(i / 60 * 1e6) for i in range(7)]
    assert source.poll(0.1) == []
    rest = source.poll(10.0)
    assert len(rest) == len(SESSION.messages) - 7
    assert source.poll(0.2) == [], "time going back does not replay"
    assert source.online() and source.presence_changes() == []


# --------------------------------------------------------------------------- the replay bridge


class RecordingBridge(MemoryBridgeBus):
    """A memory bridge that notes its calls in order."""

    def __init__(self, service: MemoryServiceBus, clocks: list[int]) -> None:
        super().__init__(service, "replay")
        self.clocks = list(clocks)
        self.calls: list[tuple[str, int]] = []

    def publish(self, topic: str, message: dict[str, Any]) -> None:
        self.calls.append((topic, message["device_time_us"]))
        super().publish(topic, message)

    def sync(self, up_to_us: int) -> None:
        self.calls.append(("sync", up_to_us))
        super().sync(up_to_us)


def test_lockstep_replay_publishes_up_to_each_clock_then_syncs_and_stops_when_the_clock_does() -> None:
    bus = MemoryServiceBus()
    bridge = RecordingBridge(bus, [])
    for t_s in (0.1, 0.2, 0.3):
        bus.publish_clock(t_s)  # queued for the bridge's next_clock
    published = replay(SESSION, bridge, live=False, idle_timeout_s=1.0, stop=lambda: False)
    syncs = [i for i, (kind, _) in enumerate(bridge.calls) if kind == "sync"]
    assert [bridge.calls[i][1] for i in syncs] == [100_000, 200_000, 300_000]
    lo = -1
    for i, clock in zip(syncs, (100_000, 200_000, 300_000), strict=True):
        before = [t for kind, t in bridge.calls[lo + 1 : i]]
        assert before and all(t <= clock for t in before), "only what the device recorded up to the clock"
        lo = i
    expected = [m for m in SESSION.messages if m[1]["device_time_us"] <= 300_000]
    assert published == len(expected)
    assert device_times(bus.inbox) == [m[1]["device_time_us"] for m in expected], "in device-time order"
    assert bus.synced_us == 300_000


class WaitingBridge(RecordingBridge):
    """Records how long the replay asked to wait for each clock (the memory bus never blocks)."""

    def __init__(self, bus: MemoryServiceBus, clocks: list[int]) -> None:
        super().__init__(bus, clocks)
        self.waits: list[tuple[bool, float]] = []  # (a clock had come before, seconds)

    def next_clock(self, timeout_s: float) -> int | None:
        self.waits.append((bool(self.calls), timeout_s))
        return super().next_clock(timeout_s)


def test_lockstep_replay_waits_the_start_timeout_for_the_first_clock_then_the_idle_timeout() -> None:
    """A service still loading its network has sent no clock yet: the idle timeout does not apply."""
    bridge = WaitingBridge(MemoryServiceBus(), [])
    assert replay(SESSION, bridge, live=False, idle_timeout_s=0.0, start_timeout_s=2.0, stop=lambda: False) == 0
    assert sum(w for _, w in bridge.waits) == pytest.approx(2.0)
    bridge = WaitingBridge(MemoryServiceBus(), [100_000])
    replay(SESSION, bridge, live=False, idle_timeout_s=0.5, start_timeout_s=100.0, stop=lambda: False)
    assert sum(w for after, w in bridge.waits if after) == pytest.approx(0.5), "after a clock: the idle timeout"


def test_replay_stops_when_asked() -> None:
    bus = MemoryServiceBus()
    bridge = RecordingBridge(bus, [100_000, 200_000])
    assert replay(SESSION, bridge, live=False, idle_timeout_s=1.0, stop=lambda: True) == 0
    assert bridge.calls == [] and bridge.clocks == [100_000, 200_000]


def test_live_replay_never_syncs_and_starts_over_when_the_clock_goes_back() -> None:
    bus = MemoryServiceBus()
    # a run to 0.2 s, then a new run from 0.1 s; no clock for a while in between
    bridge = RecordingBridge(bus, [100_000, 200_000, 100_000])
    published = replay(SESSION, bridge, live=True, idle_timeout_s=1.0, stop=lambda: not bridge.clocks)
    assert bus.synced_us == -1 and all(kind != "sync" for kind, _ in bridge.calls)
    first_run = [m[1]["device_time_us"] for m in SESSION.messages if m[1]["device_time_us"] <= 200_000]
    second_run = [m[1]["device_time_us"] for m in SESSION.messages if m[1]["device_time_us"] <= 100_000]
    assert device_times(bus.inbox) == first_run + second_run
    assert published == len(first_run) + len(second_run)


def test_live_replay_waits_for_a_clock_that_does_not_come_yet() -> None:
    bus = MemoryServiceBus()
    bridge = RecordingBridge(bus, [])
    waits = []

    def stop() -> bool:
        waits.append(1)
        if len(waits) == 3:
            bridge.clocks.append(50_000)  # the service starts
        return len(waits) > 3

    assert replay(SESSION, bridge, live=True, idle_timeout_s=0.0, stop=stop) == 4, "gaze at 0, 1/60 and 2/60 s, and 3/60 s = 50 ms"


def test_each_run_of_a_live_service_reports_only_its_own_refused_messages() -> None:
    """`coop-sim serve --repeat` keeps one bus for all its runs: a run's summary counts what the
    bus refused during that run, not since the service started."""
    from coop_sim.transport.payload import BadCounts

    class CountingSource(ReplaySource):
        bad = BadCounts()

    source = CountingSource(SESSION)
    source.bad.add("gaze", "not JSON")  # before the first run (the service was waiting)
    first = HumanStage(HIGHWAY, source)
    source.bad.add("gaze", "not JSON")
    source.bad.add("sync", "not an object")
    assert first.input_summary()["bad_messages"] == 2
    assert json.loads(first.input_summary()["bad_message_reasons"]) == {"gaze: not JSON": 1, "sync: not an object": 1}
    second = HumanStage(HIGHWAY, source)
    source.bad.add("gaze", "not JSON")
    assert second.input_summary()["bad_messages"] == 1 and first.input_summary()["bad_messages"] == 3


def arrive(bus: MemoryServiceBus, *messages: tuple[str, dict[str, Any]]) -> None:
    bus.inbox += [(topic, json.dumps(m).encode()) for topic, m in messages]


def test_live_a_press_that_overtakes_its_gaze_is_held_until_its_gaze_comes_and_recorded_then() -> None:
    """Live, the button and the eye tracker are two paths: a press (0.25 s) that arrives before the
    gaze of its moment is held until gaze of 0.25 s or later has come, then taken in and recorded
    at that step (a replay of the recording gives the same step)."""
    bus = MemoryServiceBus()
    source = BusSource(bus, lockstep=False, record=True)
    arrive(bus, *(gaze(i, i / 60) for i in range(13)), button(0, 0.25))  # gaze up to 0.2 s, then the press
    assert [topic for topic, _ in source.poll(0.3)] == ["gaze"] * 13
    arrive(bus, *(gaze(i, i / 60) for i in range(13, 19)))  # 0.217 .. 0.3 s
    assert [topic for topic, _ in source.poll(0.4)] == ["gaze"] * 6 + ["button"]
    [(_, line)] = [r for r in source.take_recording() if r[0] == "button"]
    assert line["delivered_us"] == 400_000 and line["device_time_us"] == 250_000


def test_live_a_press_whose_gaze_never_comes_waits_at_most_the_bound() -> None:
    from coop_sim.human.sources import LIVE_PRESS_WAIT_S

    bus = MemoryServiceBus()
    source = BusSource(bus, lockstep=False)
    arrive(bus, button(0, 0.25))
    released = [t for t in (0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9) if source.poll(t)]
    assert released == [pytest.approx(0.25 + LIVE_PRESS_WAIT_S + 0.05, abs=0.051)], released  # at 0.8 s, with what came


def test_in_lockstep_a_press_is_never_held() -> None:
    bus = MemoryServiceBus()
    source = BusSource(bus, lockstep=True)
    arrive(bus, button(0, 0.25))
    assert [topic for topic, _ in source.poll(0.3)] == ["button"]


def test_in_lockstep_an_online_bridge_that_does_not_sync_fails_the_run() -> None:
    bus = MemoryServiceBus()
    bus.connect_bridge("wheel")  # online, never syncs: the step cannot have the input of its moment
    source = BusSource(bus, lockstep=True)
    with pytest.raises(PeerError, match=r"lockstep: .* up to t = 0\.10 s"):
        source.poll(0.1)
    live = BusSource(bus, lockstep=False)
    assert live.poll(0.1) == [], "live, nothing is waited for"
