"""The live co-simulation service (``coop-sim serve``): one scenario at wall-clock pace, driver input
from an eye-tracker bridge over Zenoh, HMI scenes published at 10 Hz.

Unlike a batch run it never waits for the bridge: the simulation goes on at real time whether a
bridge is there or not (without one, cooperative mode behaves as automated, and the scenes say the
bridge is offline). With ``--repeat`` it starts the scenario over when it ends (a demo).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from coop_sim.contracts.columns import Mode
from coop_sim.cosim.runs import run_mode
from coop_sim.hmi.scene import ScenePublisher, check_layers
from coop_sim.human.clocks import DEFAULT_TOLERANCE_S, ClockMap
from coop_sim.human.display import Display
from coop_sim.human.session import SESSION_FILE, Session, write_session
from coop_sim.human.sources import BusSource
from coop_sim.results.run_files import write_result
from coop_sim.scenario import loader
from coop_sim.transport.bus import ServiceBus
from coop_sim.transport.link_check import LINK_WARNING_S
from coop_sim.world.road import Corridor

#: The speeds the pacer holds steps for, as multiples of real time: slower, a 0.1 s step would be a
#: sleep of minutes (1e-300 overflowed the sleep); faster, the pacing has no effect left.
SPEEDS = (0.01, 1000.0)
#: The longest wait for the bridge and an HMI page at the start, s.
MAX_WAIT_S = 3600.0


class WallClockPacer:
    """Loop observer that holds each step until its simulation time is due on the wall clock
    (``speed`` x real time). A step that is late is not made up for: the clock is re-based so the
    simulation never races to catch up."""

    def __init__(self, speed: float = 1.0) -> None:
        if not SPEEDS[0] <= speed <= SPEEDS[1]:  # NaN too
            raise ValueError(f"--speed must be a number from {SPEEDS[0]:g} to {SPEEDS[1]:g} (got {speed})")
        self.speed = speed
        self._t0_wall = 0.0
        self._t0_sim = 0.0
        self.late_steps = 0

    def on_start(self, scenario: Any, mode: str, corridor: Corridor) -> None:
        self._t0_wall, self._t0_sim = time.monotonic(), 0.0

    def on_end(self, end_reason: str) -> None:
        pass

    def on_event(self, event: Any) -> None:
        pass

    def on_step(self, snapshot: Any, record: Any, beliefs: Any) -> None:
        due = self._t0_wall + (snapshot.t_s - self._t0_sim) / self.speed
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        elif wait < -0.25:
            self.late_steps += 1
            self._t0_wall, self._t0_sim = time.monotonic(), snapshot.t_s


def wait_for_peers(bus: ServiceBus, *, bridge: bool, timeout_s: float, problem_after_s: float = LINK_WARNING_S) -> None:
    """Before the first run: wait (up to ``timeout_s``) for the eye-tracker bridge (if ``bridge``)
    and for an HMI page open in a browser, so a live session does not start unseen; after
    ``problem_after_s`` without them, say once why in one line (``bus.wait_problem``)."""
    t0 = time.monotonic()
    said = diagnosed = False
    while (waited := time.monotonic() - t0) < timeout_s:
        have_bridge = bus.bridge_listening()
        have_hmi = bus.has_viewer()
        if (have_bridge or not bridge) and have_hmi:
            return
        if not said:
            missing = [
                n for n, ok in (("the eye-tracker bridge", have_bridge or not bridge), ("an HMI page in a browser", have_hmi)) if not ok
            ]
            print(f"co-simulation service: waiting up to {timeout_s:g} s for {' and '.join(missing)}", flush=True)
            said = True
        if not diagnosed and waited >= problem_after_s:
            print(f"co-simulation service: {bus.wait_problem(bridge)}", flush=True)
            diagnosed = True
        time.sleep(0.05)
    print("co-simulation service: starting without them (the HMI shows what is offline)", flush=True)


def _wait_for_recorder(outlets: Any, timeout_s: float) -> None:
    print(f"co-simulation service: waiting up to {timeout_s:g} s for a recorder on the LSL streams", flush=True)
    if outlets.wait_for_recorder(timeout_s):
        print("co-simulation service: a recorder is on both LSL streams", flush=True)
    else:
        print("co-simulation service: starting without a recorder on both LSL streams", flush=True)


def write_live_session(run_dir: Path, scenario: str, source: BusSource, clocks: ClockMap) -> Path:
    """The driver input the run used, in simulation time with its sources (``RUN/session.gaze.jsonl``):
    the replay bridge plays it in lockstep and gives the same presses at the same steps."""
    msgs = source.take_recording()
    sources = sorted({m.get("recorded_source", "") for _, m in msgs})
    refused = ", ".join(f"{n} {k}" for k, n in clocks.refused.items()) or "none"
    desc = f"live session: {len(msgs)} messages from {', '.join(sources) or 'no source'}; refused: {refused}"
    path = run_dir / SESSION_FILE
    write_session(path, Session(scenario=scenario, description=desc, messages=tuple(msgs)))
    return path


def serve(
    scenario_name: str,
    mode: str,
    *,
    session: str,
    zenoh_port: int,
    speed: float = 1.0,
    scene_hz: float = 10.0,
    repeat: bool = False,
    seed: int | None = None,
    overrides: list[str] | None = None,
    out: Path | None = None,
    wait_s: float = 10.0,
    display: Display | None = None,
    zenoh_config: str | None = None,
    clock_tolerance_s: float = DEFAULT_TOLERANCE_S,
    lsl: bool = False,
    layers: str = "on",
    driver_layers: str = "off",
    drive_info: dict[str, Any] | None = None,
    lsl_wait_s: float = 0.0,
) -> int:
    """``layers``: whether the HMI shows the GUI's layers (a study's factor; ``off`` sends scenes
    without them, flagged ``layers: "off"``); ``driver_layers``: whether the driver view shows them
    too (``on``: scenes say ``driver_layers: "on"``; off by default, as in the paper). ``drive_info``: what identifies the drive in a study
    (participant, drive, attempt, condition, factor levels, the study file's hash), added to the
    ``drive_start`` and ``drive_end`` markers on LSL. ``lsl_wait_s``: with ``lsl``, after the wait
    for the peers, wait up to this long for a recorder on both LSL streams, so it records the drive
    from its first step."""
    from coop_sim.transport.zenoh_bus import ServiceBus as ZenohServiceBus

    if not 1.0 <= scene_hz <= 50.0:
        raise ValueError(f"--scene-hz must be within 1-50 (got {scene_hz:g})")
    check_layers(layers, driver_layers, "--")
    # everything that can refuse an argument comes before the session opens
    sc = loader.load(scenario_name, seed=seed, overrides=overrides or [])
    clocks = ClockMap(clock_tolerance_s)
    pacer = WallClockPacer(speed)
    extra: tuple[Any, ...] = ()
    recorder = None
    if lsl:  # the events and the ego's state as LSL streams (after the pacer and the publisher: stamped when a step is shown)
        from coop_sim.study.lsl_outlet import LslOutlets

        recorder = LslOutlets(session, sc.step_length_s, drive_info or {}, stamps="measured")
        extra = (recorder,)
    bus = ZenohServiceBus(session, zenoh_port or None, zenoh_config)  # 0: a free port (printed)
    try:  # from here on the session is closed whatever happens
        source = BusSource(bus, lockstep=False, clocks=clocks, record=out is not None) if mode == Mode.COOPERATIVE else None
        online = source.online if source is not None else (lambda: None)
        publisher = ScenePublisher(bus.publish_scene, online, 1.0 / scene_hz, layers=layers, driver_layers=driver_layers)
        print(
            f"co-simulation service: {sc.name} [{mode}] at {speed:g}x real time, Zenoh session {session!r} on {', '.join(bus.listen)}, "
            f"scenes at {scene_hz:g} Hz, layers {layers} (driver view {driver_layers})" + (", repeating" if repeat else ""),
            flush=True,
        )
        ready = None if recorder is None or lsl_wait_s <= 0 else lambda: _wait_for_recorder(recorder, lsl_wait_s)
        return _runs(
            bus,
            sc,
            mode,
            source,
            clocks,
            publisher,
            pacer,
            display=display,
            repeat=repeat,
            out=out,
            wait_s=wait_s,
            extra=extra,
            ready=ready,
        )
    finally:
        if recorder is not None:  # the last markers shipped to a recorder before the process ends
            recorder.close()
        bus.close()


def _runs(
    bus: ServiceBus, sc: Any, mode: str, source: BusSource | None, clocks: ClockMap, publisher: ScenePublisher, pacer: WallClockPacer,
    *, display: Display | None, repeat: bool, out: Path | None, wait_s: float, extra: tuple[Any, ...] = (), ready: Any = None,
) -> int:  # fmt: skip
    """After the wait for peers (and ``ready``: the wait for an LSL recorder), the service's runs, one
    after the other (``repeat``) until Ctrl-C or SIGTERM."""
    run = 0
    try:
        if wait_s > 0:
            wait_for_peers(bus, bridge=source is not None, timeout_s=wait_s)
            bus.take_presence_changes()  # who was there at the start is not an event of the run
        if ready is not None:
            ready()
        while True:
            # the pacer first: a step's scene goes out when the step is due, and the LSL stamps after it are when it went out
            result = run_mode(sc, mode, source=source, observers=(pacer, publisher, *extra), display=display)
            s = result.summary
            where = ""
            if out is not None:
                run_dir = out / f"run={run}"
                write_result(result, run_dir)
                if source is not None:
                    write_live_session(run_dir, sc.name, source, clocks)
                where = f" -> {run_dir}/"
            bad = f" ({s['bad_message_reasons']})" if s.get("bad_messages") else ""
            print(
                f"run {run}: {s['sim_time_s']:.1f} s, peak decel {s['peak_decel_mps2']:.2f} m/s^2, "
                f"interventions {s.get('interventions', 0)}, {pacer.late_steps} late steps, "
                f"bad messages {s.get('bad_messages', 0)}{bad}, duplicates {s.get('duplicate_messages', 0)}{where}",
                flush=True,
            )
            run += 1
            if not repeat:
                return 0
    except KeyboardInterrupt:
        if out is not None and source is not None and source.recorded:
            (out / f"run={run}").mkdir(parents=True, exist_ok=True)
            path = write_live_session(out / f"run={run}", sc.name, source, clocks)
            print(f"co-simulation service: the interrupted run's driver input -> {path}", flush=True)
        print("co-simulation service: stopped", flush=True)
        return 0
