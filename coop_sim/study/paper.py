"""The paper's questions, from a study dataset: per participant what they pressed, when and on
whom, against how they rated (the report's participant table); the comfort hypothesis (comfort
rated higher in cooperative drives even where the trajectory barely changed); and how a drive's
intervention (its target, timing and consequence) relates to its ratings, in linear mixed models
with the participant as a random effect (:func:`interventions`)."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Any

from coop_sim.contracts.events import EventKind
from coop_sim.evaluation.tables import PairedDifference, bootstrap_mean
from coop_sim.study.analysis import Data, Key, drive_value, lead_times, per_participant, subscale_value
from coop_sim.study.model import Study
from coop_sim.study.questionnaires import SCORED_TYPES, Questionnaire
from coop_sim.study.statistics import MixedFit, mixed_model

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


def pairs(data: Data) -> list[tuple[Key, Key]]:
    """(automated, cooperative): each cooperative drive with the same participant's automated drive
    of the same scenario, seed, repetition and layers."""
    by_cell: dict[tuple[Any, ...], dict[str, Key]] = defaultdict(dict)
    for key, d in data.drives.items():
        by_cell[(key[0], d["scenario"], d["seed"], d["repetition"], d["layers"])][d["mode"]] = key
    return sorted((cell["automated"], cell["cooperative"]) for cell in by_cell.values() if {"automated", "cooperative"} <= cell.keys())


def hypothesis(data: Data) -> list[HypothesisRow]:
    """Comfort rated higher in cooperative drives, where the trajectory barely changed and where it
    changed: each cooperative drive against its automated pair (:func:`pairs`)."""
    groups: dict[str, list[tuple[float, float]]] = {"barely changed": [], "changed": []}
    for a, c in pairs(data):
        dv, ca, cc = max_speed_difference(data, a, c), comfort_of(data, a), comfort_of(data, c)
        da, dc = drive_value(data, a, "peak_decel_mps2"), drive_value(data, c, "peak_decel_mps2")
        if dv is None or ca is None or cc is None or da is None or dc is None:
            continue
        groups["barely changed" if dv <= BARELY_CHANGED_MPS else "changed"].append((dc - da, cc - ca))
    return [
        HypothesisRow(g, len(v), bootstrap_mean([x for x, _ in v]), bootstrap_mean([y for _, y in v]), sum(y > 0 for _, y in v))
        for g, v in groups.items()
    ]


#: The predictors of the target-and-consequence model, per cooperative drive.
ON_CUT_IN = "injected on a cut-in"
"""1: the drive had an injection on a vehicle whose cut-in followed it; else 0."""
OTHERWISE = "injected otherwise"
"""1: the drive had injections, none followed by its vehicle's cut-in (another vehicle, or too late); else 0."""
BRAKING_CHANGE = "braking change"
"""The drive's peak braking minus its automated pair's (m/s²): the intervention's consequence."""
LEAD_TIME = "lead time"
"""The timing model's predictor: the first injection on a cut-in's lead time (its cut-in's start minus the injection, s)."""


@dataclass(frozen=True, slots=True)
class Intervention:
    """What a cooperative drive's driver did, and what came of it (the models' predictors)."""

    key: Key
    on_cut_in: float
    otherwise: float
    braking_change: float
    lead_time_s: float | None


@dataclass(frozen=True, slots=True)
class InterventionModel:
    measure: str
    """The rating: an after-drive questionnaire's overall score (``comfort.comfort``, ``nasa_tlx.raw_tlx``)."""
    label: str
    model: str
    """``target and consequence`` (every cooperative drive with an automated pair) or ``timing``
    (the drives with an injection on a cut-in)."""
    formula: str
    fit: MixedFit | None
    why_not: str = ""
    """Why there is no fit, or which predictor was left out as the same in every drive."""


def drive_interventions(data: Data) -> list[Intervention]:
    """Each cooperative drive with an automated pair and both peak brakings (practice left out)."""
    out = []
    for a, c in pairs(data):
        da, dc = drive_value(data, a, "peak_decel_mps2"), drive_value(data, c, "peak_decel_mps2")
        if da is None or dc is None:
            continue
        leads = lead_times(sorted(data.events.get(c, []), key=lambda e: e["t_s"]))
        on_cut_in = [x for x in leads if x is not None]
        out.append(
            Intervention(c, float(bool(on_cut_in)), float(bool(leads) and not on_cut_in), dc - da, on_cut_in[0] if on_cut_in else None)
        )
    return out


def overall(q: Questionnaire) -> tuple[str, ...]:
    """A questionnaire's overall scores: the subscale of all its scored items (the raw TLX, trust),
    else its composites (the SSQ's total), else every subscale (Van der Laan's two)."""
    scored = {it.number for it in q.items if it.kind in SCORED_TYPES}
    whole = tuple(n for n, items in q.subscales if set(items) == scored)
    return whole or tuple(n for n, _, _ in q.composites) or tuple(n for n, _ in q.subscales)


def ratings(study: Study) -> list[tuple[str, str, str]]:
    """(measure, questionnaire, score): the overall scores (:func:`overall`) of each questionnaire
    answered after every drive."""
    return [(f"{name}.{score}", name, score) for name in study.after_drive for score in overall(study.questionnaire(name))]


def interventions(data: Data) -> list[InterventionModel]:
    """Per rating (:func:`ratings`), two linear mixed models with a random intercept per participant
    (:func:`coop_sim.study.statistics.mixed_model`): the rating of a cooperative drive against its
    intervention's target (:data:`ON_CUT_IN`, :data:`OTHERWISE`; neither: no injection) and its
    consequence (:data:`BRAKING_CHANGE`); and, in the drives with an injection on a cut-in, against
    its timing (:data:`LEAD_TIME`). A predictor that is the same in every drive is left out, and
    the model says so."""
    drives = drive_interventions(data)
    out = []
    for measure, q, score in ratings(data.study):
        title = data.study.questionnaire(q)
        label = f"{title.title}: {score} ({'higher is better' if title.sign > 0 else 'higher is worse'})"
        rated = [(d, v) for d in drives if (v := subscale_value(data, d.key, q, score)) is not None]
        timed = [(d, v) for d, v in rated if d.lead_time_s is not None]
        for model, rows, predictors in (
            ("target and consequence", rated, {ON_CUT_IN: lambda d: d.on_cut_in, OTHERWISE: lambda d: d.otherwise,
                                               BRAKING_CHANGE: lambda d: d.braking_change}),
            ("timing", timed, {LEAD_TIME: lambda d: d.lead_time_s}),
        ):  # fmt: skip
            x = {name: [float(f(d)) for d, _ in rows] for name, f in predictors.items()}
            same = [name for name, v in x.items() if len(set(v)) < 2]
            x = {name: v for name, v in x.items() if name not in same}
            formula = f"{measure} ~ 1{''.join(f' + {n}' for n in x)} + (1 | participant)"
            left_out = f"left out, the same in every drive: {', '.join(same)}" if same else ""
            people = len({d.key[0] for d, _ in rows})
            if people < 2 or not x:
                why = f"{len(rows)} drives of {people} participant(s)"
                why += ": a random intercept needs two or more" if people < 2 else f", and no predictor varies ({left_out})"
                out.append(InterventionModel(measure, label, model, formula, None, why))
                continue
            fit = mixed_model([v for _, v in rows], x, [d.key[0] for d, _ in rows])
            if isinstance(fit, str):
                out.append(InterventionModel(measure, label, model, formula, None, "; ".join(t for t in (fit, left_out) if t)))
            else:
                out.append(InterventionModel(measure, label, model, formula, fit, left_out))
    return out
