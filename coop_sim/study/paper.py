"""The paper's questions, from a study dataset: per participant what they pressed, when and on
whom, against how they rated (the report's participant table), and the comfort hypothesis (comfort
rated higher in cooperative drives even where the trajectory barely changed)."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from coop_sim.contracts.events import EventKind
from coop_sim.evaluation.tables import PairedDifference, bootstrap_mean
from coop_sim.study.analysis import Data, Key, drive_value, lead_times, per_participant, subscale_value
from coop_sim.study.model import Study

#: A cooperative drive whose ego speed never differs from the paired automated drive's by more than this "barely changed".
BARELY_CHANGED_MPS = 0.5


@dataclass(frozen=True, slots=True)
class Press:
    drive: int
    scenario: str
    t_s: float
    vehicle: str
    outcome: str
    lead_time_s: float | None


@dataclass(frozen=True, slots=True)
class ParticipantRow:
    code: str
    group: int
    order: str
    style: str
    presses: tuple[Press, ...]
    ratings: tuple[tuple[str, float | None], ...]
    """(condition, mean drive comfort) per condition."""


def presses(data: Data, key: Key) -> list[Press]:
    """Each button press of a drive: when, on whom (the selected vehicle), what came of it."""
    events = sorted(data.events.get(key, []), key=lambda e: e["t_s"])
    leads = iter(lead_times(events))
    lead_of = {id(e): next(leads) for e in events if e["kind"] == EventKind.INJECTION}
    out = []
    for i, e in enumerate(events):
        if e["kind"] != EventKind.BUTTON:
            continue
        after = [x for x in events[i + 1 :] if x["kind"] in (EventKind.SELECTION, EventKind.SELECTION_REJECTED, EventKind.INJECTION)]
        sel = next((x for x in after if x["kind"] in (EventKind.SELECTION, EventKind.SELECTION_REJECTED)), None)
        vehicle = str(sel["vehicle_id"]) if sel is not None and sel["kind"] == EventKind.SELECTION else ""
        inj = (
            next((x for x in after if x["kind"] == EventKind.INJECTION and x["vehicle_id"] == vehicle and x["t_s"] - e["t_s"] < 1.0), None)
            if vehicle
            else None
        )
        outcome = (
            "injected"
            if inj is not None
            else f"not selected ({sel['reason']})"
            if sel is not None and not vehicle
            else "selected, no injection"
        )
        out.append(
            Press(
                key[1], data.drives[key]["scenario"], float(e["t_s"]), vehicle, outcome, lead_of.get(id(inj)) if inj is not None else None
            )
        )
    return out


def comfort_scale(study: Study) -> tuple[str, str] | None:
    """(questionnaire, score) of the comfort the paper's hypothesis is about: the first after-drive
    questionnaire whose ``construct`` is ``comfort``, whatever it is named (its first scale)."""
    for name in (*study.after_drive, *(q.name for q in study.questionnaires)):
        q = study.questionnaire(name)
        if q.construct == "comfort":
            return q.name, q.scales[0]
    return None


def comfort_of(data: Data, key: Key) -> float | None:
    """The drive's comfort rating (see :func:`comfort_scale`), towards the better pole; None if the study asks none."""
    scale = comfort_scale(data.study)
    if scale is None:
        return None
    v = subscale_value(data, key, *scale)
    return None if v is None else data.study.questionnaire(scale[0]).sign * v


def participant_rows(data: Data) -> list[ParticipantRow]:
    comfort = per_participant(data, lambda k: comfort_of(data, k))
    out = []
    for code, p in sorted(data.participants.items()):
        keys = sorted(k for k in data.drives if k[0] == code)
        pressed = tuple(x for k in keys for x in presses(data, k))
        ratings = tuple((c.label, comfort.get(code, {}).get(c.label)) for c in data.study.conditions)
        out.append(ParticipantRow(code, int(p["order_group"]), str(p["order"]), str(p.get("style") or ""), pressed, ratings))
    return out


@dataclass(frozen=True, slots=True)
class HypothesisRow:
    group: str
    pairs: int
    decel: PairedDifference
    comfort: PairedDifference
    higher: int
    """Pairs in which the cooperative drive was rated more comfortable."""


def max_speed_difference(data: Data, a: Key, b: Key) -> float | None:
    va, vb = data.speeds.get(a, {}), data.speeds.get(b, {})
    common = va.keys() & vb.keys()
    return max(abs(va[s] - vb[s]) for s in common) if common else None


def hypothesis(data: Data) -> list[HypothesisRow]:
    """Comfort rated higher in cooperative drives, where the trajectory barely changed and where it
    changed: each cooperative drive paired with the same participant's automated drive of the same
    scenario, seed, repetition and layers."""
    by_cell: dict[tuple[Any, ...], dict[str, Key]] = defaultdict(dict)
    for key, d in data.drives.items():
        by_cell[(key[0], d["scenario"], d["seed"], d["repetition"], d["layers"])][d["mode"]] = key
    groups: dict[str, list[tuple[float, float]]] = {"barely changed": [], "changed": []}
    for cell in by_cell.values():
        if {"automated", "cooperative"} <= cell.keys():
            a, c = cell["automated"], cell["cooperative"]
            dv, ca, cc = max_speed_difference(data, a, c), comfort_of(data, a), comfort_of(data, c)
            da, dc = drive_value(data, a, "peak_decel_mps2"), drive_value(data, c, "peak_decel_mps2")
            if dv is None or ca is None or cc is None or da is None or dc is None:
                continue
            groups["barely changed" if dv <= BARELY_CHANGED_MPS else "changed"].append((dc - da, cc - ca))
    return [
        HypothesisRow(g, len(v), bootstrap_mean([x for x, _ in v]), bootstrap_mean([y for _, y in v]), sum(y > 0 for _, y in v))
        for g, v in groups.items()
    ]
