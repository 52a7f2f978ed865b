"""The driver's input history: validated, de-duplicated gaze samples and the queue of presses."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

from coop_sim.contracts.errors import MessageError
from coop_sim.human.display import Display
from coop_sim.human.messages import ButtonPress, GazeSample, parse_button, parse_gaze


@dataclass(slots=True)
class InputStats:
    gaze: int = 0
    buttons: int = 0
    malformed: int = 0
    duplicate: int = 0
    out_of_order: int = 0


class HumanInput:
    """Validated, de-duplicated gaze history and button queue, fed on the loop thread (seq counted per source).

    Gaze samples arriving out of order are re-sorted into the history (the selection window is by
    device time); a sample or press whose (source, seq) was seen already is dropped as a duplicate.
    """

    def __init__(self, display: Display, history_s: float = 2.0) -> None:
        self.display = display
        self.history_s = history_s
        self.samples: deque[GazeSample] = deque()
        self.presses: deque[ButtonPress] = deque()
        self.stats = InputStats()
        self._seen_gaze: set[tuple[str, int]] = set()
        self._seen_button: set[tuple[str, int]] = set()

    def add_gaze(self, payload: dict[str, Any] | bytes | str) -> None:
        try:
            s = parse_gaze(payload, self.display)
        except MessageError:
            self.stats.malformed += 1
            return
        if (s.source, s.seq) in self._seen_gaze:
            self.stats.duplicate += 1
            return
        self._seen_gaze.add((s.source, s.seq))
        self.stats.gaze += 1
        if self.samples and s.t_s < self.samples[-1].t_s:
            self.stats.out_of_order += 1
            items = sorted([*self.samples, s], key=lambda g: g.t_s)
            self.samples = deque(items)
        else:
            self.samples.append(s)
        while self.samples and self.samples[0].t_s < self.samples[-1].t_s - self.history_s:
            self.samples.popleft()

    def add_button(self, payload: dict[str, Any] | bytes | str) -> None:
        try:
            b = parse_button(payload)
        except MessageError:
            self.stats.malformed += 1
            return
        if (b.source, b.seq) in self._seen_button:
            self.stats.duplicate += 1
            return
        self._seen_button.add((b.source, b.seq))
        self.stats.buttons += 1
        self.presses.append(b)

    def window(self, t_press_s: float, window_s: float) -> list[GazeSample]:
        return [s for s in self.samples if t_press_s - window_s <= s.t_s <= t_press_s + 1e-9 and s.valid]
