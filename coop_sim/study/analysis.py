"""The numbers of a study report, from a study dataset: within-subject comparisons of conditions,
the power table (the paper's own questions: :mod:`coop_sim.study.paper`).

Every comparison is paired per participant: a participant's value in a condition is the mean over
their finished drives in it (the practice drive left out). The contrasts follow the design
(:func:`contrasts`): with one factor, each condition minus the reference (the study's first); with
the 2 x 2 of mode x layers, the two main effects (each level's mean over the other factor's levels)
and the interaction (the mode effect without the layers minus the mode effect with them). A
participant's contrast value needs every condition the contrast names; n counts those who have it.
Each contrast has the mean with a 95 % percentile-bootstrap interval
(:func:`coop_sim.evaluation.tables.bootstrap_mean`) and a test (:class:`PairedTest`): the paired
t-test as a one-sample t-test of the contrast values (``scipy.stats.ttest_1samp``), the effect
size dz with its interval, the Wilcoxon signed-rank test as the nonparametric alternative, and the
p-value Holm-adjusted across the family (the table's contrasts). The 2 x 2 also has each measure's
repeated-measures ANOVA (:func:`anova`: statsmodels' ``AnovaRM``; its F(1, n - 1) of an effect is
the square of that effect's contrast t). A measure no participant has in every condition a
contrast names (intervention lead time: automated drives have no interventions) is not compared,
and the report says so.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from coop_sim.contracts.events import EventKind
from coop_sim.evaluation.tables import PairedDifference, bootstrap_mean
from coop_sim.study import dataset
from coop_sim.study.model import Study
from coop_sim.study.questionnaires import SCORED_TYPES
from coop_sim.study.statistics import AnovaEffect, PairedTest, contrasts, factorial, holm, paired_test, participants_needed, rm_anova

#: Objective measures: summary column (or a derived one), label, unit.
OBJECTIVE = (
    ("peak_decel_mps2", "peak braking", "m/s²"),
    ("peak_jerk_mps3", "peak jerk", "m/s³"),
    ("rms_jerk_mps3", "RMS jerk", "m/s³"),
    ("min_ttc_s", "minimum TTC", "s"),
    ("interventions", "interventions taken", ""),
    ("lead_time_s", "intervention lead time (cut-in start minus injection)", "s"),
)

Key = tuple[str, int]  # (participant, drive)


@dataclass(frozen=True, slots=True)
class Comparison:
    measure: str
    label: str
    unit: str
    reference: str
    other: str
    means: tuple[float, float]
    """The mean over the participants who have the contrast of the conditions weighted + (other)
    and - (reference); NaN for an interaction."""
    difference: PairedDifference
    contrast: str = ""
    effect: str = ""
    test: PairedTest | None = None


@dataclass(frozen=True, slots=True)
class PowerRow:
    label: str
    """The measure and the contrast (``peak braking: cooperative - automated``)."""
    unit: str
    n: int
    mean_d: float
    sd_d: float
    dz: float
    n_needed: int | None
    """Participants for 80 % power at alpha 0.05 (two-sided paired t-test), None when dz is 0 or undefined."""


@dataclass(frozen=True, slots=True)
class Data:
    study: Study
    drives: dict[Key, dict[str, Any]]
    summaries: dict[Key, dict[str, Any]]
    events: dict[Key, list[dict[str, Any]]]
    responses: dict[Key, list[dict[str, Any]]]
    participants: dict[str, dict[str, Any]]
    speeds: dict[Key, dict[int, float]]
    """The ego's speed per step of each drive (the hypothesis' "trajectory barely changed")."""
    synthetic: bool
    left_out: dict[str, dict[str, Any]] = field(default_factory=dict)
    """The participants whose data are kept but not analysed (declined, withdrawn, excluded, or
    stopped where the study says so): their ``participants`` rows."""
    stages: dict[str, dict[str, list[dict[str, Any]]]] = field(default_factory=dict)
    """participant -> stage (``before``, ``after``) -> the answers of the session's own stages."""


def _by_key(rows: Iterable[dict[str, Any]]) -> dict[Key, list[dict[str, Any]]]:
    out: dict[Key, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        out[(str(r["participant"]), int(r["drive"]))].append(r)
    return dict(out)


def load(layout: dataset.StudyLayout, study: Study) -> Data:
    """The dataset's finished drives (practice left out) of the participants it analyses: one whose
    ``analysed`` is false (withdrawn, excluded, declined; their files stay) is left out."""
    everyone = {str(r["participant"]): r for r in dataset.rows(dataset.read(layout, "participants"))}
    left_out = {p: r for p, r in everyone.items() if r.get("analysed") is False}
    people = {p: r for p, r in everyone.items() if p not in left_out}
    drives = {
        k: v[0]
        for k, v in _by_key(dataset.rows(dataset.read(layout, "drives"))).items()
        if v[0]["status"] == "done" and not v[0]["practice"] and k[0] in people
    }
    summaries = {k: v[0] for k, v in _by_key(dataset.rows(dataset.read(layout, "summary"))).items() if k in drives}
    cols = ["participant", "drive", "t_s", "kind", "vehicle_id", "reason"]
    events = {k: v for k, v in _by_key(dataset.rows(dataset.read(layout, "events", cols))).items() if k in drives}
    responses = {k: v for k, v in _by_key(dataset.rows(dataset.read(layout, "responses"))).items() if k in drives}
    stages: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in dataset.rows(dataset.read(layout, "stage_responses")):
        if str(r["participant"]) in people:
            stages[str(r["participant"])][str(r["stage"])].append(r)
    synthetic = any(r.get("synthetic") for r in people.values()) or any(r.get("synthetic") for rs in responses.values() for r in rs)
    ego = dataset.read(layout, "ego", ["participant", "drive", "step", "speed_mps"])
    speeds: dict[Key, dict[int, float]] = defaultdict(dict)
    for p, d, step, v in zip(ego.get("participant", []), ego.get("drive", []), ego.get("step", []), ego.get("speed_mps", []), strict=True):
        if (str(p), int(d)) in drives:
            speeds[(str(p), int(d))][int(step)] = float(v)
    return Data(
        study, drives, summaries, events, responses, people, dict(speeds), synthetic, left_out, {p: dict(v) for p, v in stages.items()}
    )


def lead_times(events: list[dict[str, Any]]) -> list[float | None]:
    """Per injection, the time from it to its vehicle's next cut_in_start (None if none follows)."""
    cuts = [(e["t_s"], e["vehicle_id"]) for e in events if e["kind"] == EventKind.CUT_IN_START]
    out: list[float | None] = []
    for e in events:
        if e["kind"] == EventKind.INJECTION:
            later = [t for t, v in cuts if v == e["vehicle_id"] and t >= e["t_s"]]
            out.append(min(later) - e["t_s"] if later else None)
    return out


def drive_value(data: Data, key: Key, measure: str) -> float | None:
    if measure == "lead_time_s":
        leads = [x for x in lead_times(data.events.get(key, [])) if x is not None]
        return sum(leads) / len(leads) if leads else None
    value = data.summaries.get(key, {}).get(measure)
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else float(value)


def subscale_value(data: Data, key: Key, questionnaire: str, subscale: str) -> float | None:
    answers = {
        int(r["item"]): int(r["position"]) if r.get("value") is None else float(r["value"])
        for r in data.responses.get(key, [])
        if r["questionnaire"] == questionnaire and r.get("kind", "scale") in SCORED_TYPES
    }
    if not answers:
        return None
    return data.study.questionnaire(questionnaire).scores(answers)[subscale]


def per_participant(data: Data, value: Any) -> dict[str, dict[str, float]]:
    """participant -> condition -> mean of ``value(key)`` over the participant's drives in it."""
    acc: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for key, d in data.drives.items():
        v = value(key)
        if v is not None:
            acc[key[0]][d["condition"]].append(v)
    # math.fsum: the exactly rounded sum, so the same values in another order give the same mean
    # (layers that change no trajectory give identical cells, and their contrasts exactly zero)
    return {p: {c: math.fsum(vs) / len(vs) for c, vs in cs.items()} for p, cs in acc.items()}


def with_holm(cs: list[Comparison]) -> list[Comparison]:
    """The comparisons with their p-values Holm-adjusted across them (one family)."""
    adjusted = holm([c.test.p if c.test is not None else math.nan for c in cs])
    return [c if c.test is None else replace(c, test=replace(c.test, p_holm=p)) for c, p in zip(cs, adjusted, strict=True)]


def compare(data: Data, value: Any, measure: str, label: str, unit: str) -> list[Comparison]:
    """Each contrast of the design, paired per participant; a contrast nobody has every condition
    of is left out (:func:`not_compared` says which)."""
    table = per_participant(data, value)
    out = []
    for k in contrasts(data.study):
        have = [cs for cs in table.values() if all(c in cs for c, _ in k.weights)]
        if not have:
            continue
        d = [math.fsum(w * cs[c] for c, w in k.weights) for cs in have]
        plus = [c for c, w in k.weights if w > 0]
        minus = [c for c, w in k.weights if w < 0]
        means = (
            (math.nan, math.nan)
            if k.effect == "mode x layers"
            else (
                float(np.mean([np.mean([cs[c] for c in minus]) for cs in have])),
                float(np.mean([np.mean([cs[c] for c in plus]) for cs in have])),
            )
        )
        out.append(Comparison(measure, label, unit, k.reference, k.other, means, bootstrap_mean(d), k.name, k.effect, paired_test(d)))
    return out


def not_compared(data: Data) -> list[str]:
    """The objective measures (labels) some contrast could not compare, with why."""
    out = []
    for m, label, _ in OBJECTIVE:
        table = per_participant(data, lambda k, m=m: drive_value(data, k, m))
        missing = [k.name for k in contrasts(data.study) if not any(all(c in cs for c, _ in k.weights) for cs in table.values())]
        if missing:
            conds = sorted({c for cs in table.values() for c in cs})
            out.append(f"{label}: not compared for {'; '.join(missing)} (values only in {', '.join(conds) or 'no condition'})")
    return out


@dataclass(frozen=True, slots=True)
class Measure:
    measure: str
    label: str
    unit: str
    value: Any
    """key -> the drive's value (None: none)."""


def objective_measures(data: Data) -> list[Measure]:
    return [Measure(m, label, unit, lambda k, m=m: drive_value(data, k, m)) for m, label, unit in OBJECTIVE]


def subjective_measures(data: Data) -> list[Measure]:
    """Every score of every questionnaire of the study, labelled with which way is better."""
    out = []
    for q in data.study.questionnaires:
        better = "higher is better" if q.sign > 0 else "higher is worse"
        for sub in q.scales:
            out.append(
                Measure(f"{q.name}.{sub}", f"{q.title}: {sub} ({better})", "", lambda k, q=q.name, s=sub: subscale_value(data, k, q, s))
            )
    return out


def comparisons(data: Data, measures: list[Measure]) -> list[Comparison]:
    """Every contrast of every measure, Holm-adjusted across them (one family)."""
    return with_holm([c for m in measures for c in compare(data, m.value, m.measure, m.label, m.unit)])


def objective(data: Data) -> list[Comparison]:
    return comparisons(data, objective_measures(data))


def subjective(data: Data) -> list[Comparison]:
    return comparisons(data, subjective_measures(data))


@dataclass(frozen=True, slots=True)
class AnovaRow:
    measure: str
    label: str
    anova: AnovaEffect


def anova(data: Data, measures: list[Measure], tested: list[Comparison]) -> list[AnovaRow]:
    """The 2 x 2 repeated-measures ANOVA of each measure (statsmodels' ``AnovaRM`` of the
    participants' cell means, the participants with every cell), its main effects and interaction
    Holm-adjusted across the table (one family). An effect whose contrast has no spread (every
    participant's is the same, e.g. layers that change no trajectory) is not tested and left out,
    as its contrast in ``tested`` is. None outside a 2 x 2."""
    if not factorial(data.study):
        return []
    has_test = {(c.measure, c.effect) for c in tested if c.effect and c.test is not None}
    label_of = {c.label: (c.mode, c.layers) for c in data.study.conditions}
    rows = []
    for m in measures:
        table = per_participant(data, m.value)
        cells = {p: {label_of[c]: v for c, v in cs.items()} for p, cs in table.items()}
        rows += [AnovaRow(m.measure, m.label, e) for e in rm_anova(cells) if (m.measure, e.effect) in has_test]
    adjusted = holm([r.anova.p for r in rows])
    return [replace(r, anova=replace(r.anova, p_holm=p)) for r, p in zip(rows, adjusted, strict=True)]


def power(comparisons: list[Comparison]) -> list[PowerRow]:
    """Participants needed to find each paired difference of this cohort's size with a two-sided
    paired t-test (:func:`coop_sim.study.statistics.participants_needed`: statsmodels' power of the
    t-test), dz = mean / sd of the differences."""
    out = []
    for c in comparisons:
        label = f"{c.label}: {c.contrast}" if c.contrast else c.label
        d = np.asarray(c.difference.differences, dtype=float)
        if d.size < 2:
            out.append(PowerRow(label, c.unit, int(d.size), float(d.mean()) if d.size else math.nan, math.nan, math.nan, None))
            continue
        sd = float(d.std(ddof=1))
        dz = float(d.mean()) / sd if sd > 0 else math.nan
        out.append(PowerRow(label, c.unit, int(d.size), float(d.mean()), sd, dz, participants_needed(dz)))
    return out
