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
"""

from __future__ import annotations

import sys
from collections import Counter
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
        self.offsets[src] = off
        return True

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
        off = message.get("clock_offset_us", self.offsets.get(str(src)))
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
