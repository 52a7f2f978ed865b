"""The LSL eye-tracker bridge: a gaze stream of Lab Streaming Layer -> ``coop.gaze/1`` on Zenoh.

    python gaze/lsl_bridge.py --session NAME [--port P | --zenoh-config FILE] [--mapping gaze/lsl_mapping.toml] [--display paper3]

Resolves the stream the mapping file names (by name or type), reads its samples (normalised panel
coordinates, validity, confidence; the channel layout from the mapping file) and publishes each as
a gaze sample of source ``lsl`` with the liveliness token ``bridge/lsl``. Clocks: a sample's LSL
time stamp plus the stream's ``time_correction()`` is its time on this machine's LSL clock (with a
``device_time`` channel: the tracker's own clock, its offset to the LSL clock measured from the
arrivals, least delay of the last 500); the offset of this machine's LSL clock to the simulation
clock is measured from the service's clock messages. ``device_time_us`` + ``clock_offset_us`` is
the sample's simulation time; the offset is also published on ``offset/lsl`` once a second. Without
a time correction (the stream's host does not answer) samples are refused with a logged reason.
Ctrl-C / SIGTERM stop it. pylsl is imported by this file only.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import time
from collections import deque
from pathlib import Path

try:
    import coop_sim  # noqa: F401 - installed or on the path
except ImportError:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from coop_sim.contracts.errors import CoopSimError
from coop_sim.human.display import load_display
from coop_sim.human.lsl_mapping import gaze_from_sample, load_mapping

DEFAULT_MAPPING = Path(__file__).resolve().parent / "lsl_mapping.toml"


def say(line: str) -> None:
    print(f"lsl bridge: {line}", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--session", required=True)
    ap.add_argument("--port", type=int, default=7447)
    ap.add_argument("--zenoh-config", default=None)
    ap.add_argument("--mapping", type=Path, default=DEFAULT_MAPPING)
    ap.add_argument("--display", default=None)
    ap.add_argument("--resolve-timeout", type=float, default=30.0)
    args = ap.parse_args(argv)
    try:
        mapping = load_mapping(args.mapping)
        display = load_display(args.display)
    except CoopSimError as exc:
        print(f"lsl bridge: error: {exc}", file=sys.stderr)
        return 2
    import pylsl

    from coop_sim.transport.zenoh_bus import BridgeBus

    prop, value = ("name", mapping.stream_name) if mapping.stream_name else ("type", mapping.stream_type)
    found = pylsl.resolve_byprop(prop, value, 1, args.resolve_timeout)
    if not found:
        print(f"lsl bridge: error: no LSL stream with {prop} {value!r} within {args.resolve_timeout:g} s", file=sys.stderr)
        return 2
    info = found[0]
    if info.channel_count() < mapping.channels_needed:
        print(f"lsl bridge: error: stream {info.name()!r} has {info.channel_count()} channels, the mapping needs {mapping.channels_needed}",
              file=sys.stderr)  # fmt: skip
        return 2
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    signal.signal(signal.SIGINT, lambda *_: stop.update(now=True))
    inlet = pylsl.StreamInlet(info, max_buflen=5)
    bus = BridgeBus(args.session, args.port, "lsl", args.zenoh_config)
    say(f"stream {info.name()!r} ({info.type()}, {info.channel_count()} channels) -> Zenoh session {args.session!r}")
    sim_offsets: deque[tuple[float, float]] = deque()  # (monotonic, simulation - LSL clock, s)
    device_offsets: deque[float] = deque(maxlen=500)  # LSL clock - device clock (s), per sample
    tc: float | None = None
    next_tc = next_offset = 0.0
    seq = refused = waiting = 0
    try:
        while not stop["now"]:
            now = time.monotonic()
            while (s := bus.clock_sub.try_recv()) is not None:
                try:
                    t_us = int(json.loads(s.payload.to_bytes())["t_us"])
                except (ValueError, KeyError, TypeError):
                    continue
                off = t_us * 1e-6 - pylsl.local_clock()
                if sim_offsets and abs(off - sim_offsets[-1][1]) > 1.0:
                    sim_offsets.clear()  # a new run
                sim_offsets.append((now, off))
            while sim_offsets and sim_offsets[0][0] < now - 1.0:
                sim_offsets.popleft()
            if now >= next_tc:
                next_tc = now + 2.0
                try:
                    tc = inlet.time_correction(timeout=1.0)
                except (TimeoutError, pylsl.LostError) as exc:
                    if tc is not None or refused == 0:
                        say(
                            f"no time correction from stream {info.name()!r} ({type(exc).__name__}): its samples are refused until it answers"
                        )
                    tc = None
            samples, stamps = inlet.pull_chunk(timeout=0.02)
            for sample, ts in zip(samples, stamps, strict=True):
                if tc is None:
                    refused += 1
                    continue
                if not sim_offsets:
                    waiting += 1
                    continue
                t_local = ts + tc
                sim_off = max(o for _, o in sim_offsets)
                if mapping.device_time is not None:
                    device = float(sample[mapping.device_time])
                    device_offsets.append(t_local - device)
                    offset_s = min(device_offsets) + sim_off
                else:
                    device, offset_s = t_local, sim_off
                msg = gaze_from_sample(mapping, sample, device, seq, display, round(offset_s * 1e6))
                if msg is None:
                    refused += 1
                    continue
                bus.publish("gaze", msg)
                seq += 1
                if now >= next_offset:
                    next_offset = now + 1.0
                    bus.publish_offset(msg["clock_offset_us"], stream=info.name(), time_correction_s=tc)
    finally:
        bus.close()
        say(f"stopped: {seq} samples published, {refused} refused, {waiting} before the simulation clock")
    return 0


if __name__ == "__main__":
    sys.exit(main())
