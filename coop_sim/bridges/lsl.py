"""The LSL eye-tracker bridge: a tracker's Lab Streaming Layer streams -> the driver's gaze and
button on Zenoh.

    coop-sim bridge lsl --session NAME [--port P | --zenoh-config FILE] [--mapping gaze/lsl/FILE.toml] [--display paper3]
    coop-sim bridge lsl --calibrate "X,Y X,Y X,Y X,Y" [--mapping FILE] [--calibrate-to "U,V ..."]

``--calibrate`` connects to nothing: it prints the ``[surface] homography`` (to paste into the
mapping file) that takes the four points where the tracker reported the surface's top-left,
top-right, bottom-right and bottom-left corners (as the stream gives them: the mapping's
``[coordinates]`` apply) to those corners, or to the surface points of ``--calibrate-to``
(:mod:`coop_sim.human.surface_fit`).

The mapping file (:mod:`coop_sim.human.lsl_mapping`; examples per vendor layout in ``gaze/lsl/``)
names a gaze stream, a marker stream of buttons, or both, by name or type. Each gaze sample is
published as a ``coop.gaze/1`` sample, each marker the mapping counts as a press as a
``coop.button/1`` press, with source ``lsl`` (``--name``) and the liveliness token ``bridge/lsl``.
Channels named by label are looked up in the stream's description when it is found.

Clocks (``[time]`` of the mapping): ``stamps = "stream"``, a sample's LSL time stamp mapped to
this machine's LSL clock by liblsl's clock sync (:class:`coop_sim.transport.lsl.Inlet`);
``receipt``, the time the bridge pulled it; ``estimated``, the stamps are the tracker's own clock
and, as with a ``device_time`` channel (in ``device_time_unit``), its offset to the LSL clock is
measured from the arrivals (least delay of the last 500, :class:`coop_sim.human.clocks.OneWayOffset`).
This machine's LSL clock is mapped to the simulation clock, which runs at the service's ``--speed``
x real time, by a fit of the service's clock messages (:class:`coop_sim.human.clocks.SimClock`).
``device_time_us`` + ``clock_offset_us`` is the message's simulation time (the offset is the
message's own: it depends on its time unless the speed is 1); the offset is also published on
``offset/lsl`` once a second, with the rate and the device time it holds at.

Refused, counted and logged (the first of each kind, then every 1000th), and the bridge goes on:
a stream's samples while its host does not answer time corrections; a sample whose time stamp or
``device_time`` is not a time (NaN, an infinity, beyond the wire's microsecond range); a sample
whose simulation time is more than 0.5 s from the simulation clock (the service would refuse it:
a tracker's own clock stamped as LSL time, the line says which ``[time]`` to set). The summary
line at the end gives the counts. A bridge that has not linked to the service within 3 s says why
in one line (:class:`coop_sim.transport.link_check.LinkWatch`). Ctrl-C / SIGTERM stop it. pylsl (the
``[lsl]`` extra) is behind :mod:`coop_sim.transport.lsl`.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from coop_sim.bridges.args import bridge_bus, check_names, credentials_problem, fail, parser, seconds, stop_flag
from coop_sim.contracts.errors import CoopSimError
from coop_sim.human.clocks import DEFAULT_TOLERANCE_S, OneWayOffset, SimClock
from coop_sim.human.display import Display, load_display
from coop_sim.human.lsl_mapping import (
    Homography,
    LslMapping,
    StreamRef,
    button_from_marker,
    gaze_from_sample,
    homography_of,
    load_mapping,
    resolve,
)
from coop_sim.paths import gaze_dir
from coop_sim.transport import lsl

PROG = "coop-sim bridge lsl"
MISSING_PYLSL = "the LSL bridge needs pylsl: pip install 'coop-sim[lsl]'"


def default_mapping() -> Path:
    return gaze_dir() / "lsl" / "coop_sim.toml"


def say(line: str) -> None:
    print(f"{PROG}: {line}", file=sys.stderr, flush=True)


def find(ref: StreamRef, timeout_s: float, stamps: str = "stream", dejitter: bool = False) -> lsl.Inlet:
    return lsl.find(ref.predicate(), ref.describe(), timeout_s, say, stamps, dejitter)


def main(argv: list[str] | None = None) -> int:
    ap = parser(PROG, __doc__, "lsl")
    ap.add_argument("--mapping", type=Path, default=None, help="the streams' mapping file (default: gaze/lsl/coop_sim.toml)")
    ap.add_argument("--display", default=None, help="the display set-up of services/displays.toml (default: the paper's three panels)")
    ap.add_argument(
        "--resolve-timeout", type=seconds(0, 3600), default=30.0, help="how long to look for each stream, s (default %(default)s)"
    )
    ap.add_argument(
        "--calibrate", default=None, metavar="POINTS",
        help="print the [surface] homography from the tracker's readings at the surface's corners: 'X,Y X,Y X,Y X,Y', top left, top "
        "right, bottom right, bottom left, in the mapping's coordinates (connects to nothing)",
    )  # fmt: skip
    ap.add_argument(
        "--calibrate-to", default=None, metavar="POINTS",
        help="with --calibrate: where on the surface the measured points are (normalised, origin top left; default its corners)",
    )  # fmt: skip
    calibrating = argparse.ArgumentParser(add_help=False)  # --calibrate connects to nothing: no --session needed
    for name in ("--calibrate", "--calibrate-to", "--mapping"):
        calibrating.add_argument(name, default=None)
    known, _ = calibrating.parse_known_args(argv)
    if known.calibrate is not None and not {"-h", "--help"} & set(argv if argv is not None else sys.argv[1:]):
        return calibrate(known)
    args = ap.parse_args(argv)
    if (problem := check_names(args) or credentials_problem(args)) is not None:
        return fail(PROG, problem)
    try:
        mapping = load_mapping(args.mapping or default_mapping())
        display = load_display(args.display)
    except CoopSimError as exc:
        return fail(PROG, str(exc))
    try:
        lsl.pylsl()
    except lsl.MissingPylsl:
        return fail(PROG, MISSING_PYLSL)
    stop = stop_flag()
    try:
        with bridge_bus(args, PROG) as bus:  # first: a wrong port or session is named while the streams are looked for
            m = mapping
            gaze = find(m.stream, args.resolve_timeout, m.stamps, m.dejitter) if m.stream is not None else None
            markers = find(m.buttons.stream, args.resolve_timeout) if m.buttons is not None else None
            surface = find(m.surface_stream, args.resolve_timeout) if m.surface_stream is not None else None
            mapping = resolve(m, gaze.labels() if gaze else [], markers.labels() if markers else [], surface.labels() if surface else [])
            streams = " and ".join(i.describe() for i in (gaze, markers, surface) if i)
            say(f"stream {streams} -> Zenoh session {args.session!r}")
            bridge = Bridge(bus, mapping, display, gaze, markers, surface)
            while not stop():
                bridge.step(time.monotonic())
    except CoopSimError as exc:
        return fail(PROG, str(exc))
    c = bridge.counts
    say(f"stopped: {c['gaze']} samples and {c['button']} presses published, "
        f"{bridge.refused()} refused ({c['bad_time']} not stamped with a finite time, {c['off_clock']} off the simulation clock), "
        f"{c['waiting']} before the simulation clock")  # fmt: skip
    return 0


def calibrate(args: Any) -> int:
    """``--calibrate``: the mapping's ``[surface]`` table on stdout, its fit on stderr."""
    from coop_sim.human import surface_fit

    try:
        mapping = load_mapping(Path(args.mapping) if args.mapping else default_mapping())
        measured = surface_fit.parse_points(args.calibrate)
        targets = surface_fit.parse_points(args.calibrate_to, "--calibrate-to") if args.calibrate_to else surface_fit.CORNERS
        result = surface_fit.calibrate(mapping, measured, targets)
    except CoopSimError as exc:
        return fail(PROG, str(exc))
    say(f"{len(measured)} points fitted, largest residual {result.max_residual:.2g} (normalised); paste into {mapping.source}:")
    if mapping.surface_stream is not None:
        say("the mapping names a surface stream: a fixed homography replaces it (right only while the camera stays where it was)")
    print(surface_fit.surface_toml(result), end="", flush=True)
    return 0


#: The largest time a message can carry, s: ``device_time_us`` is below 2**62 us on the wire.
MAX_TIME_S = 2**62 * 1e-6


def micros(seconds: Any) -> int | None:
    """A time in seconds as whole microseconds; None for what is not a time (NaN, an infinity, not
    a number, beyond :data:`MAX_TIME_S`)."""
    try:
        x = float(seconds)
    except (TypeError, ValueError):
        return None
    return round(x * 1e6) if math.isfinite(x) and abs(x) < MAX_TIME_S else None


class Bridge:
    """The streams -> the bus, one step at a time (on the caller's thread)."""

    def __init__(
        self, bus: Any, mapping: LslMapping, display: Display, gaze: lsl.Inlet | None, markers: lsl.Inlet | None,
        surface: lsl.Inlet | None = None,
    ) -> None:  # fmt: skip
        self.local_clock: Callable[[], float] = lsl.local_clock
        self.bus, self.mapping, self.display, self.gaze, self.markers = bus, mapping, display, gaze, markers
        self.surface = surface
        self.homography: Homography | None = None
        """The surface stream's latest homography (None: no surface seen in the latest frame)."""
        # the simulation clock against this machine's LSL clock, from the service's clock messages
        self.sim = SimClock(window_s=1.0, stale_s=1.0)
        self.device = OneWayOffset(window_s=None, keep=500, jump_us=None)  # the tracker's clock - the LSL clock, per sample
        self.counts = {"gaze": 0, "button": 0, "waiting": 0, "unmapped": 0, "bad_time": 0, "off_clock": 0}
        self.tolerance_us = round(DEFAULT_TOLERANCE_S * 1e6)
        self.warn: Callable[[str], None] = say
        self._next_offset = 0.0

    def refused(self) -> int:
        c = self.counts
        return c["unmapped"] + c["bad_time"] + c["off_clock"] + sum(i.refused for i in (self.gaze, self.markers) if i)

    def _time_us(self, inlet: lsl.Inlet, what: str, seconds: Any) -> int | None:
        """``seconds`` in microseconds, or None: refused, counted, logged the first time and every 1000th."""
        us = micros(seconds)
        if us is None:
            self.counts["bad_time"] += 1
            n = self.counts["bad_time"]
            if n == 1 or n % 1000 == 0:
                self.warn(f"refused a sample of stream {inlet.name!r} ({n} so far): its {what} is {seconds!r}, not a time in seconds")
        return us

    def _offset_us(self, device_us: int, local_us: int, now: float) -> int | None:
        """``clock_offset_us`` of a message stamped ``device_us`` that is ``local_us`` on this
        machine's LSL clock: its simulation time - ``device_us`` (None: no simulation clock yet)."""
        sim_us = self.sim.to_sim_us(local_us, now)
        return None if sim_us is None else sim_us - device_us

    def _on_clock(self, device_us: int, offset_us: int, local_us: int, now: float) -> bool:
        """Whether a message at ``device_us + offset_us`` (``local_us`` on this machine's LSL clock)
        is near the simulation clock (the service refuses it beyond its tolerance); if not: refused
        here, counted, logged with the fix."""
        local_now_us = round(self.local_clock() * 1e6)
        late_us = (self.sim.to_sim_us(local_now_us, now) or 0) - (device_us + offset_us)
        if abs(late_us) <= self.tolerance_us:
            return True
        self.counts["off_clock"] += 1
        n = self.counts["off_clock"]
        if n == 1 or n % 1000 == 0:
            fix = (
                'its time stamps are on another clock: set [time] stamps = "estimated" (a tracker\'s own clock) or "receipt" in the mapping'
                if self.mapping.device_time is None and self.mapping.stamps == "stream"
                else "check [time] and the device_time channel's unit in the mapping"
            )
            self.warn(f"refused a sample ({n} so far): it maps to {-late_us * 1e-6:+.3f} s from the simulation clock "
                      f"({(local_us - local_now_us) * 1e-6:+.3f} s on this machine's LSL clock; tolerance {self.tolerance_us * 1e-6:g} s "
                      f"of simulation time); {fix}")  # fmt: skip
        return False

    def step(self, now: float) -> None:
        while (t_us := self.bus.next_clock(0.0)) is not None:
            self.sim.observe(t_us, round(self.local_clock() * 1e6), now)
        if self.surface is not None:
            for sample, _ in self.surface.pull(now):
                self.homography = homography_of(self.mapping, sample)
        if self.gaze is not None:
            for sample, t_local in self.gaze.pull(now):
                if (t_local_us := self._time_us(self.gaze, "time stamp", t_local)) is not None:
                    self._gaze(self.gaze, sample, t_local_us, now)
        if self.markers is not None and self.mapping.buttons is not None:
            for sample, t_local in self.markers.pull(now):
                if (t_marker_us := self._time_us(self.markers, "time stamp", t_local)) is None:
                    continue
                offset_us = self._offset_us(t_marker_us, t_marker_us, now)
                if offset_us is None:
                    self.counts["waiting"] += 1
                    continue
                msg = button_from_marker(self.mapping.buttons, sample, t_local, self.counts["button"], offset_us)
                if msg is not None and self._on_clock(msg["device_time_us"], offset_us, t_marker_us, now):
                    self.bus.publish("button", msg)
                    self.counts["button"] += 1
        if self.gaze is None and self.markers is not None:
            time.sleep(0.01)  # a marker stream alone: nothing else paces the loop

    def _gaze(self, inlet: lsl.Inlet, sample: list[Any], t_us: int, now: float) -> None:
        """``t_us``: the sample's time stamp (the LSL clock here; the tracker's with ``estimated``)."""
        m = self.mapping
        own_clock = m.device_time is not None or m.stamps == "estimated"
        device_us = t_us
        if m.device_time is not None:
            raw = sample[m.device_time] if isinstance(m.device_time, int) and m.device_time < len(sample) else None
            try:
                raw = float(raw) * m.device_time_s  # type: ignore[arg-type]
            except (TypeError, ValueError):
                pass
            tracker_us = self._time_us(inlet, "device_time channel", raw)
            if tracker_us is None:
                return
            device_us = tracker_us
        if self.sim.rate(now) is None:
            self.counts["waiting"] += 1
            return
        local_us = device_us
        if own_clock:
            # the tracker's clock against the LSL clock (both real time: an offset): at the sample's
            # LSL stamp, or (estimated, receipt) at its arrival, the least delayed of the recent ones the nearest
            self.device.observe(device_us, t_us if m.stamps == "stream" else round(self.local_clock() * 1e6), now)
            local_us = device_us - (self.device.offset_us() or 0)
        offset_us = self._offset_us(device_us, local_us, now)
        if offset_us is None:
            self.counts["waiting"] += 1
            return
        if not self._on_clock(device_us, offset_us, local_us, now):
            return
        msg = gaze_from_sample(m, sample, device_us * 1e-6, self.counts["gaze"], self.display, offset_us, self.homography)
        if msg is None:
            self.counts["unmapped"] += 1
            return
        self.bus.publish("gaze", msg)
        self.counts["gaze"] += 1
        if now >= self._next_offset:
            self._next_offset = now + 1.0
            self.bus.publish_offset(
                offset_us, stream=inlet.name, time_correction_s=inlet.tc, rate=self.sim.rate(now), device_time_us=device_us
            )


if __name__ == "__main__":
    sys.exit(main())
