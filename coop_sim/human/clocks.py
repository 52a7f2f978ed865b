"""Device clocks -> the simulation clock: what a live gaze sample or press is stamped with.

Every ``coop.gaze/1`` and ``coop.button/1`` message carries ``device_time_us``, the time on the clock
of the device that measured it (the eye tracker's, the browser page's). A live bridge adds
``source`` (its name) and ``clock_offset_us``, its latest measurement of ``simulation time - device
time`` (LSL: the stream's ``time_correction`` plus the bridge's offset to the service's clock
messages; the pointer: the page's clock against the HMI service's, plus the HMI service's offset
to the clock messages), and publishes the same offset on ``coop/v1/S/offset/<source>``
(``coop.clock-offset/1``). The service maps ``sim_time_us = device_time_us + clock_offset_us``.

A message with no offset (none in it, none published for its source) is taken as stamped in
simulation time: the replay bridge's (a recorded session); the human input's clock window then
refuses it if it is from the future or too old. A message whose mapped simulation time is more
than ``tolerance_s`` from the service's clock, or whose offset is not an integer, is refused:
counted per reason and logged (the first of each reason, then every 100th), never used.

The simulation clock runs at the service's ``--speed`` x real time, not at the pace of a device
clock: a live bridge maps its clock to the simulation's with :class:`SimClock`, a fit of the
service's clock messages against their receipt (rate and offset), so the offset of a message is
``SimClock.to_sim_us(t) - t`` at its own time ``t``, not one number for all. Between two clocks
that both run at real time (a tracker's and the LSL clock, the page's and the HMI service's) an
offset alone is the map: :class:`OneWayOffset` from messages stamped by their sender (a tracker's
own time stamps: the least delayed is the nearest) and :class:`RoundTripOffset` from request and
answer (the HMI service's pings to the driver view's page). The LSL bridge (``bridges/lsl.py``) and
the HMI service's driver input (``hmi/driver_input.py``) use them.

A ``coop.clock-offset/1`` message may carry ``rate`` (simulation seconds per device second) and
``device_time_us`` (the device time at which ``offset_us`` holds): the service then maps a message
without an offset of its own along that line, ``offset_us + (rate - 1) * (device - device_time_us)``.
"""

from __future__ import annotations

import itertools
import math
import statistics
import sys
from collections import Counter, deque
from collections.abc import Callable
from typing import Any

DEFAULT_TOLERANCE_S = 0.5


def _log(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


class ClockMap:
    def __init__(self, tolerance_s: float = DEFAULT_TOLERANCE_S, log: Callable[[str], None] = _log) -> None:
        if not tolerance_s > 0:
            raise ValueError(f"clock tolerance must be > 0 s (got {tolerance_s})")
        self.tolerance_us = round(tolerance_s * 1e6)
        self.offsets: dict[str, int] = {}
        """Latest offset (us) each source published on its offset key."""
        self.rates: dict[str, tuple[float, int]] = {}
        """... and its (rate, device time us the offset holds at), when it said."""
        self.refused: Counter[str] = Counter()
        self.mapped = 0
        self.log = log
        self.last_refusal = ""

    def note_offset(self, message: Any) -> bool:
        """Take in a ``coop.clock-offset/1`` message (False: malformed, ignored)."""
        if not isinstance(message, dict):
            return False
        src, off = message.get("source"), message.get("offset_us")
        if not isinstance(src, str) or isinstance(off, bool) or not isinstance(off, int):
            return False
        rate, at = message.get("rate", 1.0), message.get("device_time_us", 0)
        if isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 < rate < math.inf:
            rate = 1.0
        if isinstance(at, bool) or not isinstance(at, int):
            rate, at = 1.0, 0
        self.offsets[src] = off
        self.rates[src] = (float(rate), at)
        return True

    def published_offset(self, source: str, device_us: int) -> Any:
        """The offset ``source`` published, at device time ``device_us`` (along its rate), or None."""
        off = self.offsets.get(source)
        rate, at = self.rates.get(source, (1.0, 0))
        return off + round((rate - 1.0) * (device_us - at)) if isinstance(off, int) and rate != 1.0 else off

    def _refuse(self, kind: str, line: str) -> None:
        self.refused[kind] += 1
        self.last_refusal = line
        if self.refused[kind] == 1 or self.refused[kind] % 100 == 0:
            self.log(f"clock: refused ({self.refused[kind]} so far, {kind}): {line}")

    def to_sim(self, topic: str, message: Any, now_s: float) -> Any | None:
        """The message with ``sim_time_us`` added, or None (refused and counted). Messages that are
        not objects pass unchanged (the parser counts them as malformed)."""
        if not isinstance(message, dict) or "source" not in message:
            return message
        src = message["source"]
        device = message.get("device_time_us")
        if isinstance(device, bool) or not isinstance(device, int):
            return message  # malformed: the parser says so
        off = message["clock_offset_us"] if "clock_offset_us" in message else self.published_offset(str(src), device)
        if off is None:
            # no offset in the message and none published for its source: stamped in simulation time
            # (the replay bridge, a recorded session); the human input's own clock window judges it
            return message
        if isinstance(off, bool) or not isinstance(off, int):
            self._refuse("bad offset", f"{topic} from {src!r}: clock_offset_us must be an integer (microseconds), got {off!r}")
            return None
        sim_us = device + off
        now_us = round(now_s * 1e6)
        if abs(sim_us - now_us) > self.tolerance_us:
            self._refuse(
                "beyond tolerance",
                f"{topic} from {src!r}: device time {device * 1e-6:.3f} s maps to simulation time {sim_us * 1e-6:.3f} s, "
                f"{(sim_us - now_us) * 1e-6:+.3f} s from the simulation clock {now_s:.3f} s (tolerance {self.tolerance_us * 1e-6:g} s)",
            )
            return None
        self.mapped += 1
        return {**message, "sim_time_us": sim_us}


class OneWayOffset:
    """The offset ``sender's clock - receiver's clock`` (us) of messages the sender stamps when it
    sends them and the receiver when it takes them in. Delay only ever makes ``sent - received``
    smaller, so the largest of the recent ones is the nearest (the least delayed).

    Kept: the messages of the last ``window_s`` before the latest one (None: no time window), at most
    ``keep`` of them (None: no limit). A jump of more than ``jump_us`` starts over (the simulation
    clock went back for a new run, or the pace was re-based). ``offset_us(now_s)`` is None before a
    message, or when the latest is older than ``stale_s`` (None: never stale). ``now_s`` is a
    monotonic clock in seconds.
    """

    def __init__(
        self, *, window_s: float | None = 1.0, keep: int | None = None, stale_s: float | None = None, jump_us: int | None = 1_000_000
    ) -> None:
        self.window_s, self.stale_s, self.jump_us = window_s, stale_s, jump_us
        self._seen: deque[tuple[float, int]] = deque(maxlen=keep)
        """(now_s, sent - received us) of the messages kept."""

    def observe(self, sent_us: int, received_us: int, now_s: float) -> None:
        off = sent_us - received_us
        if self.jump_us is not None and self._seen and abs(off - self._seen[-1][1]) > self.jump_us:
            self._seen.clear()
        self._seen.append((now_s, off))
        if self.window_s is not None:
            while self._seen[0][0] < now_s - self.window_s:
                self._seen.popleft()

    def offset_us(self, now_s: float | None = None) -> int | None:
        if not self._seen or (self.stale_s is not None and now_s is not None and now_s - self._seen[-1][0] > self.stale_s):
            return None
        return max(o for _, o in self._seen)


class SimClock:
    """The sender's clock (the simulation's, from the service's clock messages) as a line against
    the receiver's: ``sent = rate * received + intercept``. The simulation runs at the service's
    ``--speed`` x real time (slower while it lags), so the rate is fitted, not taken as 1.

    Delay only makes a receipt later, so the true line lies on or above every (receipt, sent)
    point: the rate is that of the line above all of the last ``keep`` messages nearest to them on
    average (the upper hull's edge over their mean receipt time; Moon, Skelly and Towsley, "Estimation
    and removal of clock skew from network delay measurements", INFOCOM 1999), so messages held up
    by load, or taken in together from a queue, do not tilt it. Along that rate the least delayed
    message of the last ``window_s`` (at least the last three) places the line. The sender's clock going back (a new run) or a message more than
    ``jump_us`` off the line (the pace was re-based after a late step) starts over. Unknown (None)
    before messages spanning ``min_span_s``, when the fitted rate is not positive, or when the
    latest message is older than ``stale_s`` and three message intervals (a slow simulation sends
    them seconds apart). ``now_s``: a monotonic clock in seconds.
    """

    def __init__(
        self, *, keep: int = 48, window_s: float = 1.0, stale_s: float = 2.0, min_span_s: float = 0.3, jump_us: int = 1_000_000
    ) -> None:
        self.window_s, self.stale_s, self.jump_us = window_s, stale_s, jump_us
        self.min_span_us = round(min_span_s * 1e6)
        self._seen: deque[tuple[float, int, int]] = deque(maxlen=keep)
        """(now_s, sent us, received us) of the messages kept."""
        self._fit: tuple[float, int, int] | None = None
        """(rate, sent us, received us): the line through the anchor (sent, received) at that rate."""

    def observe(self, sent_us: int, received_us: int, now_s: float) -> None:
        if self._seen and (sent_us < self._seen[-1][1] or self._off_line(sent_us, received_us)):
            self._seen.clear()
        self._seen.append((now_s, sent_us, received_us))
        self._fit = self._refit()

    def _off_line(self, sent_us: int, received_us: int) -> bool:
        predicted = self._at(received_us)
        return predicted is not None and abs(sent_us - predicted) > self.jump_us

    def _refit(self) -> tuple[float, int, int] | None:
        seen = list(self._seen)
        if seen[-1][2] - seen[0][2] < self.min_span_us:
            return None
        rate = _upper_line_rate([(received, sent) for _, sent, received in seen])
        if rate is None or not 0 < rate < math.inf:
            return None
        last_s = seen[-1][0]
        recent = [m for k, m in enumerate(seen) if m[0] >= last_s - self.window_s or k >= len(seen) - 3]
        _, sent, received = max(recent, key=lambda m: m[1] - rate * m[2])
        return rate, sent, received

    def _at(self, received_us: int) -> int | None:
        if self._fit is None:
            return None
        rate, sent, received = self._fit
        return sent + round(rate * (received_us - received))

    def _stale(self, now_s: float | None) -> bool:
        if now_s is None or not self._seen:
            return not self._seen
        times = [m[0] for m in self._seen]
        interval = statistics.median(b - a for a, b in itertools.pairwise(times)) if len(times) > 1 else 0.0
        return now_s - times[-1] > max(self.stale_s, 3 * interval)

    def rate(self, now_s: float | None = None) -> float | None:
        """Sender seconds per receiver second, or None (see the class)."""
        return None if self._fit is None or self._stale(now_s) else self._fit[0]

    def to_sim_us(self, received_us: int, now_s: float | None = None) -> int | None:
        """The sender's clock (us) at the receiver's time ``received_us``, or None (see the class)."""
        return None if self._stale(now_s) else self._at(received_us)


def _upper_line_rate(points: list[tuple[int, int]]) -> float | None:
    """The slope of the line on or above every (x, y) point with the least mean distance above
    them: the upper convex hull's edge over the points' mean x (None: fewer than two distinct x)."""
    top: dict[int, int] = {}
    for x, y in points:
        top[x] = max(y, top.get(x, y))
    hull: list[tuple[int, int]] = []
    for p in sorted(top.items()):  # Andrew's monotone chain, upper half (exact: integers)
        while (
            len(hull) >= 2 and (hull[-1][0] - hull[-2][0]) * (p[1] - hull[-2][1]) - (hull[-1][1] - hull[-2][1]) * (p[0] - hull[-2][0]) >= 0
        ):
            hull.pop()
        hull.append(p)
    if len(hull) < 2:
        return None
    mean_x = sum(x for x, _ in points) / len(points)
    a, b = next(((a, b) for a, b in itertools.pairwise(hull) if b[0] >= mean_x), (hull[-2], hull[-1]))
    return (b[1] - a[1]) / (b[0] - a[0])


class RoundTripOffset:
    """The offset ``our clock - their clock`` (us) by request and answer, as NTP does: we stamp a
    request ``sent_us``, they answer with their clock ``their_us``, we take the answer in at
    ``received_us``; their clock read at the middle of the round trip gives the offset, wrong by at
    most half the round trip. The exchange of least round trip of the last ``keep`` is the estimate;
    round trips that are negative or of ``max_rtt_us`` and more are dropped."""

    def __init__(self, *, keep: int = 8, max_rtt_us: int = 5_000_000) -> None:
        self.max_rtt_us = max_rtt_us
        self._exchanges: deque[tuple[int, int]] = deque(maxlen=keep)
        """(round trip, ours - theirs) in us."""

    def exchange(self, sent_us: int, their_us: int, received_us: int) -> None:
        rtt = received_us - sent_us
        if 0 <= rtt < self.max_rtt_us:
            self._exchanges.append((rtt, (sent_us + received_us) // 2 - their_us))

    def best(self) -> tuple[int, int] | None:
        """(ours - theirs, its round trip) of the exchange of least round trip, or None before one."""
        if not self._exchanges:
            return None
        rtt, off = min(self._exchanges)
        return off, rtt
