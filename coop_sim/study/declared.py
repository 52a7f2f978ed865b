"""What a study file declares beyond the design's contrasts, analysed: its ``[[hypotheses]]``
(each a measure, a contrast and a direction, tested in that direction and Holm-adjusted across the
declared family: a preregistered analysis) and the questionnaires its session asks both before the
first drive and after the last (a pre/post SSQ: after minus before, paired per participant)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from coop_sim.evaluation.tables import bootstrap_mean
from coop_sim.study.analysis import OBJECTIVE, Comparison, Data, compare, drive_value, subscale_value, with_holm
from coop_sim.study.model import Hypothesis
from coop_sim.study.questionnaires import SCORED_TYPES, Questionnaire
from coop_sim.study.statistics import holm, paired_test


def _scale_of(rows: list[dict[str, Any]], q: Questionnaire, scale: str) -> float | None:
    answers = {
        int(r["item"]): int(r["position"]) if r.get("value") is None else float(r["value"])
        for r in rows
        if r["questionnaire"] == q.name and r.get("kind", "scale") in SCORED_TYPES
    }
    return q.scores(answers)[scale] if answers else None


def stage_changes(data: Data) -> list[Comparison]:
    """Each score of a questionnaire asked both before the first drive and after the last (a pre/post
    SSQ): after minus before, paired per participant, Holm-adjusted across these comparisons."""
    plan = data.study.session
    out = []
    for name in [n for n in plan.before if n in plan.after]:
        q = data.study.questionnaire(name)
        better = "higher is better" if q.sign > 0 else "higher is worse"
        for scale in q.scales:
            pairs = [
                (b, a)
                for st in data.stages.values()
                if (b := _scale_of(st.get("before", []), q, scale)) is not None
                and (a := _scale_of(st.get("after", []), q, scale)) is not None
            ]
            if not pairs:
                continue
            d = [a - b for b, a in pairs]
            means = (float(np.mean([b for b, _ in pairs])), float(np.mean([a for _, a in pairs])))
            out.append(Comparison(f"{name}.{scale}", f"{q.title}: {scale} ({better})", "", "before", "after", means,
                                  bootstrap_mean(d), "after - before", "", paired_test(d)))  # fmt: skip
    return with_holm(out)


@dataclass(frozen=True, slots=True)
class HypothesisResult:
    hypothesis: Hypothesis
    comparison: Comparison | None
    """The contrast's comparison with the hypothesis' own (one-sided) test; None: nobody has it."""
    p_holm: float
    decision: str
    """``supported`` (Holm-adjusted p below alpha, the mean in the declared direction), ``not supported``, ``not tested``."""


def declared(data: Data) -> list[HypothesisResult]:
    """The study's ``[[hypotheses]]``, each tested in its direction (``scipy.stats.ttest_1samp``'s
    alternative), Holm-adjusted across the declared hypotheses (one family, declared in advance)."""
    found: list[Comparison | None] = []
    value: Any
    for h in data.study.hypotheses:
        if h.measure in dict((m, 1) for m, _, _ in OBJECTIVE):
            label, unit = next((lab, u) for m, lab, u in OBJECTIVE if m == h.measure)
            value = lambda k, m=h.measure: drive_value(data, k, m)  # noqa: E731
        else:
            qn, scale = h.measure.split(".", 1)
            label, unit = f"{data.study.questionnaire(qn).title}: {scale}", ""
            value = lambda k, q=qn, s=scale: subscale_value(data, k, q, s)  # noqa: E731
        cs = [c for c in compare(data, value, h.measure, label, unit) if c.contrast == h.contrast]
        if not cs:
            found.append(None)
            continue
        found.append(replace(cs[0], test=paired_test(cs[0].difference.differences, h.direction)))
    adjusted = holm([c.test.p if c is not None and c.test is not None else math.nan for c in found])
    out = []
    for h, got, p in zip(data.study.hypotheses, found, adjusted, strict=True):
        if got is None or got.test is None:
            out.append(HypothesisResult(h, got, math.nan, "not tested"))
            continue
        out.append(HypothesisResult(h, got, p, "supported" if p < h.alpha else "not supported"))
    return out
