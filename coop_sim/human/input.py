"""The driver's input history: validated, de-duplicated gaze samples and the queue of presses.

Every message is parsed and checked (:mod:`coop_sim.human.messages`); one that fails is counted by
kind and reason (:class:`~coop_sim.transport.payload.BadCounts`) and dropped. Then, against the
simulation clock ``now``:

- a sample or press stamped more than ``future_s`` ahead of the clock is refused (``from the
  future``): it never enters the history, so it can neither trim the genuine samples behind it nor
  make them look out of order;
- a gaze sample older than ``history_s`` behind the clock is refused (``too old``): no press could
  use it;
- the history is trimmed by the clock, never by the newest sample;
- a sample or press whose (source, seq) was seen is dropped as a duplicate; sequence numbers are
  per source, so one source never shadows another's messages. At most ``max_sources`` sources.

A press stamped long before the clock is kept: the human stage refuses it with the feedback
"press too old" (:data:`~coop_sim.contracts.wire.PRESS_TOO_OLD`), so the driver learns why.
"""

from __future__ import annotations

import bisect
import json
from collections import deque
from dataclasses import dataclass
from typing import Any

from coop_sim.human.display import Display
from coop_sim.human.messages import ButtonPress, GazeSample, parse_button, parse_gaze
from coop_sim.transport.payload import BadCounts, BadMessage, SeenSeqs


@dataclass(slots=True)
class InputStats:
    gaze: int = 0
    buttons: int = 0
    malformed: int = 0
    """Refused messages of every reason (the reasons: ``HumanInput.bad``)."""
    duplicate: int = 0
    out_of_order: int = 0


@dataclass(frozen=True, slots=True)
class InputLimits:
    history_s: float = 2.0
    """Gaze kept behind the simulation clock (and the oldest a sample may be on arrival)."""
    future_s: float = 0.5
    """How far ahead of the simulation clock a device time may be (clock offset, jitter)."""
    max_press_age_s: float = 2.0
    """A press older than this when it is handled is refused with "press too old"."""
    max_sources: int = 8
    seen_per_source: int = 100_000
    """Sequence numbers remembered per source and topic (the oldest are forgotten beyond it)."""


class HumanInput:
    """Validated, de-duplicated gaze history and button queue, fed on the loop thread (seq counted per source).

    Gaze samples arriving out of order are sorted into the history (the selection window is by
    device time).
    """

    def __init__(self, display: Display, history_s: float = 2.0, limits: InputLimits | None = None) -> None:
        self.display = display
        self.limits = limits or InputLimits(history_s=history_s)
        self.history_s = self.limits.history_s
        self.samples: list[GazeSample] = []
        self._times: list[float] = []
        self._gaze_sources: set[str] = set()
        """The sources that sent gaze (a press of one of them is read with its own gaze)."""
        self.presses: deque[ButtonPress] = deque()
        self.stats = InputStats()
        self.bad = BadCounts()
        self._seen = SeenSeqs(self.limits.max_sources, self.limits.seen_per_source)
        self._now: float | None = None

    def _refuse(self, kind: str, reason: str) -> None:
        self.stats.malformed += 1
        self.bad.add(kind, reason)

    def _clock(self, kind: str, t_s: float, now_s: float | None, *, past_s: float | None) -> bool:
        """Whether ``t_s`` is plausible at simulation time ``now_s`` (counts the refusal if not)."""
        if now_s is None:
            return True
        if t_s > now_s + self.limits.future_s:
            self._refuse(kind, "from the future")
            return False
        if past_s is not None and t_s < now_s - past_s:
            self._refuse(kind, "too old")
            return False
        return True

    def _first_time(self, topic: str, source: str, seq: int) -> bool:
        """Whether (topic, source, seq) is new (remembers it; counts a duplicate or a source too many)."""
        verdict = self._seen.first(topic, source, seq)
        if verdict == "duplicate":
            self.stats.duplicate += 1
        elif verdict != "new":
            self._refuse(topic, verdict)
        return verdict == "new"

    def add_gaze(self, payload: dict[str, Any] | bytes | str, now_s: float | None = None) -> None:
        """One gaze message, received at simulation time ``now_s`` (None: no clock checks)."""
        try:
            s = parse_gaze(payload, self.display)
        except BadMessage as exc:
            self._refuse("gaze", exc.reason)
            return
        if not self._clock("gaze", s.t_s, now_s, past_s=self.history_s) or not self._first_time("gaze", s.source, s.seq):
            return
        self.stats.gaze += 1
        self._gaze_sources.add(s.source)
        if self.samples and s.t_s < self._times[-1]:
            self.stats.out_of_order += 1
        i = bisect.bisect_right(self._times, s.t_s)
        self.samples.insert(i, s)
        self._times.insert(i, s.t_s)
        now = s.t_s if now_s is None else now_s
        self._now = now if self._now is None else max(self._now, now)
        cut = bisect.bisect_left(self._times, self._now - self.history_s)
        if cut:
            del self.samples[:cut], self._times[:cut]

    def add_button(self, payload: dict[str, Any] | bytes | str, now_s: float | None = None) -> None:
        try:
            b = parse_button(payload)
        except BadMessage as exc:
            self._refuse("button", exc.reason)
            return
        if not self._clock("button", b.t_s, now_s, past_s=None) or not self._first_time("button", b.source, b.seq):
            return
        self.stats.buttons += 1
        self.presses.append(b)

    def too_old(self, press: ButtonPress, now_s: float) -> bool:
        """Whether ``press`` is too old to act on at ``now_s`` (the stage refuses it with feedback)."""
        return press.t_s < now_s - self.limits.max_press_age_s

    def window(self, t_press_s: float, window_s: float, source: str | None = None) -> list[GazeSample]:
        """Valid samples in [t - window, t]. With ``source``: a press is read with its own bridge's
        gaze when that bridge sends gaze (the replay bridge, a tracker with its own button); a press
        from a button-only source (the driver view's button, a console button) with the gaze of the
        other sources (the eye tracker). Only the bridge may publish either (access control)."""
        lo = bisect.bisect_left(self._times, t_press_s - window_s)
        hi = bisect.bisect_right(self._times, t_press_s + 1e-9)
        valid = [s for s in self.samples[lo:hi] if s.valid]
        if source is None or source not in self._gaze_sources:
            return valid
        return [s for s in valid if s.source == source]


def input_summary(*counts: BadCounts, duplicates: int = 0) -> dict[str, Any]:
    """The summary columns of the driver's input: refused messages (total and by ``kind: reason``,
    as JSON) and duplicates dropped."""
    merged = BadCounts().merged(*counts)
    return {
        "bad_messages": merged.total,
        "bad_message_reasons": json.dumps(merged.as_dict()),
        "duplicate_messages": duplicates,
    }
