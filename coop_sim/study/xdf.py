"""A session's LabRecorder file (XDF, read with pyxdf) joined to the study dataset: the recipe
``docs/STUDY.md`` shows (a unit test keeps the doc's copy equal to this code).

The drives' ``CoopSimEvents`` markers (:mod:`coop_sim.study.lsl_outlet`) carry participant, drive
and attempt on their ``drive_start`` and ``drive_end``; the dataset's ``drives`` row of a drive says
which attempt its data are (``attempts``). So a drive's window on the LSL clock is the time between
the two markers of that attempt, and any other stream of the file (the eye tracker's gaze, the
ego's state) is cut to it. pyxdf is the ``dev`` extra's (``pip install pyxdf``), imported when a
file is read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from coop_sim.study import dataset
from coop_sim.study.lsl_outlet import MARKERS_NAME


@dataclass(frozen=True, slots=True)
class DriveSamples:
    row: dict[str, Any]
    """The drive's row of the dataset's ``drives`` table."""
    t0: float
    t1: float
    """The LSL times of the drive's ``drive_start`` and ``drive_end`` markers (its attempt in the dataset)."""
    start: dict[str, Any]
    """The ``drive_start`` marker."""
    stamps: np.ndarray
    values: np.ndarray
    """The samples of the chosen stream inside [t0, t1]: their LSL times, and a row per sample."""


def load(path: str | Path) -> list[dict[str, Any]]:
    """The streams of an XDF file (pyxdf's ``load_xdf``, its clock offsets applied)."""
    import pyxdf

    streams, _ = pyxdf.load_xdf(str(path))
    return list(streams)


# xdf-recipe:begin
def markers(streams: list[dict[str, Any]]) -> list[tuple[float, dict[str, Any]]]:
    """Every CoopSimEvents marker of the file, decoded, in time order: (LSL time, marker)."""
    found = [
        (float(t), json.loads(v[0]))
        for s in streams
        if s["info"]["name"][0] == MARKERS_NAME
        for t, v in zip(s["time_stamps"], s["time_series"], strict=True)
    ]
    return sorted(found, key=lambda x: x[0])


def drive_window(
    events: list[tuple[float, dict[str, Any]]], participant: str, drive: int, attempt: int
) -> tuple[float, float, dict[str, Any]]:
    """The LSL times of one attempt's drive_start and drive_end markers, and the drive_start marker."""

    def at(kind: str) -> tuple[float, dict[str, Any]]:
        ident = (participant, drive, attempt)
        return next((t, e) for t, e in events if e["kind"] == kind and (e.get("participant"), e.get("drive"), e.get("attempt")) == ident)

    (t0, start), (t1, _) = at("drive_start"), at("drive_end")
    return t0, t1, start


def drive_samples(streams: list[dict[str, Any]], study_dir: str | Path, participant: str, drive: int, stream_type: str) -> DriveSamples:
    """The samples of the file's stream of type ``stream_type`` (``Gaze``: the eye tracker's) within
    one drive of the study dataset: its ``drives`` row says which attempt the dataset holds."""
    rows = dataset.rows(dataset.read(dataset.StudyLayout(Path(study_dir)), "drives"))
    row = next(r for r in rows if (r["participant"], r["drive"]) == (participant, drive))
    t0, t1, start = drive_window(markers(streams), participant, drive, row["attempts"])
    s = next(s for s in streams if s["info"]["type"][0] == stream_type)
    inside = (s["time_stamps"] >= t0) & (s["time_stamps"] <= t1)
    return DriveSamples(row, t0, t1, start, s["time_stamps"][inside], np.asarray(s["time_series"])[inside])


# xdf-recipe:end
