"""Videos of presses for the study report (``coop-sim study report OUT --videos N``).

For each of the first N participants who pressed, the first press of their first drive with a
press (the practice drive left out), from the driver's seat with the recorded gaze, as
``OUT/report/videos/<code>-drive<N>-press1.mp4``; the report links every such file it finds. The
capture itself (headless Chromium and an encoder) lives above this package: the command line hands
:func:`capture_presses` a :data:`Capture`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from coop_sim.study import dataset
from coop_sim.study.paper import ParticipantRow

Capture = Callable[[Path, str, Path], Path]
"""``(dataset root, run partition, STEM.mp4) -> the file written`` (the run's first press, ``STEM-press1.mp4``)."""


@dataclass(frozen=True, slots=True)
class PressVideo:
    code: str
    drive: int
    t_s: float

    @property
    def name(self) -> str:
        return f"{self.code}-drive{self.drive}-press1.mp4"

    @property
    def run(self) -> str:
        return f"participant={self.code}/drive={self.drive}"


def video_dir(layout: dataset.StudyLayout) -> Path:
    return layout.root / "report" / "videos"


def first_presses(rows: Sequence[ParticipantRow]) -> list[PressVideo]:
    """Each participant's first press of the first drive they pressed in (participants without a press left out)."""
    out = []
    for p in rows:
        if p.presses:
            drive = min(x.drive for x in p.presses)
            out.append(PressVideo(p.code, drive, min(x.t_s for x in p.presses if x.drive == drive)))
    return out


def existing(layout: dataset.StudyLayout, rows: Sequence[ParticipantRow]) -> dict[str, PressVideo]:
    """The participants whose press video is there, by code."""
    return {v.code: v for v in first_presses(rows) if (video_dir(layout) / v.name).is_file()}


def capture_presses(layout: dataset.StudyLayout, rows: Sequence[ParticipantRow], count: int, capture: Capture) -> list[Path]:
    """Capture the press videos of the first ``count`` participants who pressed; a video already there is kept."""
    written = []
    for v in first_presses(rows)[:count]:
        path = video_dir(layout) / v.name
        if not path.is_file():
            got = capture(layout.root, v.run, path.with_name(path.name.removesuffix("-press1.mp4") + ".mp4"))
            if got != path:
                raise RuntimeError(f"the capture of {v.run} wrote {got}, not {path}")
        written.append(path)
    return written
