"""The LSL eye-tracker bridge: a tracker's Lab Streaming Layer streams -> the driver's gaze and
button on Zenoh.

    coop-sim bridge lsl --session NAME [--port P | --zenoh-config FILE] [--mapping gaze/lsl/FILE.toml] [--display paper3]

The mapping file (:mod:`coop_sim.human.lsl_mapping`; examples per vendor layout in ``gaze/lsl/``)
names a gaze stream, a marker stream of buttons, or both, by name or type. Each gaze sample is
published as a ``coop.gaze/1`` sample, each marker the mapping counts as a press as a
``coop.button/1`` press, with source ``lsl`` (``--name``) and the liveliness token ``bridge/lsl``.
Channels named by label are looked up in the stream's description when it is found.

Clocks: a sample's LSL time stamp plus its stream's ``time_correction()`` is its time on this
machine's LSL clock (with a ``device_time`` channel: the tracker's own clock, its offset to the LSL
clock measured from the arrivals, least delay of the last 500); the offset of this machine's LSL
clock to the simulation clock is measured from the service's clock messages (both:
:class:`coop_sim.human.clocks.OneWayOffset`). ``device_time_us`` + ``clock_offset_us`` is the
message's simulation time; the offset is also published on ``offset/lsl`` once a second. Without a
time correction (the stream's host does not answer) a stream's samples are refused with a logged
reason; so is a sample whose time stamp or ``device_time`` channel is not a time (NaN, an
infinity, beyond the wire's microsecond range): counted, the first of each kind logged, and the
bridge goes on. The summary line at the end gives the counts. Ctrl-C / SIGTERM stop it. pylsl (the ``[lsl]`` extra) is behind :mod:`coop_sim.transport.lsl`.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from coop_sim.bridges.args import bridge_bus, check_names, credentials_problem, fail, parser, seconds, stop_flag
from coop_sim.contracts.errors import CoopSimError
from coop_sim.human.clocks import OneWayOffset
from coop_sim.human.display import Display, load_display
from coop_sim.human.lsl_mapping import LslMapping, StreamRef, button_from_marker, gaze_from_sample, load_mapping, resolve
from coop_sim.paths import gaze_dir
from coop_sim.transport import lsl

PROG = "coop-sim bridge lsl"
MISSING_PYLSL = "the LSL bridge needs pylsl: pip install 'coop-sim[lsl]'"


def default_mapping() -> Path:
    return gaze_dir() / "lsl" / "coop_sim.toml"


def say(line: str) -> None:
    print(f"{PROG}: {line}", file=sys.stderr, flush=True)


def find(ref: StreamRef, timeout_s: float) -> lsl.Inlet:
    prop, value = ref.query()
    return lsl.find(prop, value, timeout_s, say)


def main(argv: list[str] | None = None) -> int:
    ap = parser(PROG, __doc__, "lsl")
    ap.add_argument("--mapping", type=Path, default=None, help="the streams' mapping file (default: gaze/lsl/coop_sim.toml)")
    ap.add_argument("--display", default=None, help="the display set-up of services/displays.toml (default: the paper's three panels)")
    ap.add_argument(
        "--resolve-timeout", type=seconds(0, 3600), default=30.0, help="how long to look for each stream, s (default %(default)s)"
    )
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
    try:
        gaze = find(mapping.stream, args.resolve_timeout) if mapping.stream is not None else None
        markers = find(mapping.buttons.stream, args.resolve_timeout) if mapping.buttons is not None else None
        mapping = resolve(mapping, gaze.labels() if gaze else [], markers.labels() if markers else [])
    except CoopSimError as exc:
        return fail(PROG, str(exc))
    stop = stop_flag()
    try:
        with bridge_bus(args) as bus:
            streams = " and ".join(i.describe() for i in (gaze, markers) if i)
            say(f"stream {streams} -> Zenoh session {args.session!r}")
            bridge = Bridge(bus, mapping, display, gaze, markers)
            while not stop():
                bridge.step(time.monotonic())
    except CoopSimError as exc:
        return fail(PROG, str(exc))
    say(f"stopped: {bridge.counts['gaze']} samples and {bridge.counts['button']} presses published, "
        f"{bridge.refused()} refused ({bridge.counts['bad_time']} not stamped with a finite time), "
        f"{bridge.counts['waiting']} before the simulation clock")  # fmt: skip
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

    def __init__(self, bus: Any, mapping: LslMapping, display: Display, gaze: lsl.Inlet | None, markers: lsl.Inlet | None) -> None:
        self.local_clock: Callable[[], float] = lsl.local_clock
        self.bus, self.mapping, self.display, self.gaze, self.markers = bus, mapping, display, gaze, markers
        # simulation clock - this machine's LSL clock, from the service's clock messages of the last second
        self.sim = OneWayOffset(window_s=1.0, stale_s=1.0)
        self.device = OneWayOffset(window_s=None, keep=500, jump_us=None)  # the tracker's clock - the LSL clock, per sample
        self.counts = {"gaze": 0, "button": 0, "waiting": 0, "unmapped": 0, "bad_time": 0}
        self.warn: Callable[[str], None] = say
        self._next_offset = 0.0

    def refused(self) -> int:
        return self.counts["unmapped"] + self.counts["bad_time"] + sum(i.refused for i in (self.gaze, self.markers) if i)

    def _time_us(self, inlet: lsl.Inlet, what: str, seconds: Any) -> int | None:
        """``seconds`` in microseconds, or None: refused, counted, logged the first time and every 1000th."""
        us = micros(seconds)
        if us is None:
            self.counts["bad_time"] += 1
            n = self.counts["bad_time"]
            if n == 1 or n % 1000 == 0:
                self.warn(f"refused a sample of stream {inlet.name!r} ({n} so far): its {what} is {seconds!r}, not a time in seconds")
        return us

    def step(self, now: float) -> None:
        while (t_us := self.bus.next_clock(0.0)) is not None:
            self.sim.observe(t_us, round(self.local_clock() * 1e6), now)
        if self.gaze is not None:
            for sample, t_local in self.gaze.pull(now):
                if (t_local_us := self._time_us(self.gaze, "time stamp", t_local)) is not None:
                    self._gaze(self.gaze, sample, t_local_us, now)
        if self.markers is not None and self.mapping.buttons is not None:
            for sample, t_local in self.markers.pull(now):
                if self._time_us(self.markers, "time stamp", t_local) is None:
                    continue
                sim_us = self.sim.offset_us(now)
                if sim_us is None:
                    self.counts["waiting"] += 1
                    continue
                msg = button_from_marker(self.mapping.buttons, sample, t_local, self.counts["button"], sim_us)
                if msg is not None:
                    self.bus.publish("button", msg)
                    self.counts["button"] += 1
        if self.gaze is None and self.markers is not None:
            time.sleep(0.01)  # a marker stream alone: nothing else paces the loop

    def _gaze(self, inlet: lsl.Inlet, sample: list[Any], t_local_us: int, now: float) -> None:
        device_us = t_local_us
        if self.mapping.device_time is not None:
            tracker_us = self._time_us(inlet, "device_time channel", sample[self.mapping.device_time])  # type: ignore[index]
            if tracker_us is None:
                return
            device_us = tracker_us
        sim_us = self.sim.offset_us(now)
        if sim_us is None:
            self.counts["waiting"] += 1
            return
        if self.mapping.device_time is not None:
            self.device.observe(device_us, t_local_us, now)
            offset_us = sim_us - (self.device.offset_us() or 0)
        else:
            offset_us = sim_us
        msg = gaze_from_sample(self.mapping, sample, device_us * 1e-6, self.counts["gaze"], self.display, offset_us)
        if msg is None:
            self.counts["unmapped"] += 1
            return
        self.bus.publish("gaze", msg)
        self.counts["gaze"] += 1
        if now >= self._next_offset:
            self._next_offset = now + 1.0
            self.bus.publish_offset(offset_us, stream=inlet.name, time_correction_s=inlet.tc)


if __name__ == "__main__":
    sys.exit(main())
