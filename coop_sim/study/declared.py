"""What a study file declares beyond the design's contrasts, analysed: the questionnaires its
session asks both before the first drive and after the last (a pre/post SSQ: after minus before,
paired per participant)."""

from __future__ import annotations

from typing import Any

import numpy as np

from coop_sim.evaluation.tables import bootstrap_mean
from coop_sim.study.analysis import Comparison, Data, with_holm
from coop_sim.study.questionnaires import SCORED_TYPES, Questionnaire
from coop_sim.study.statistics import paired_test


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
