"""``coop-sim study report OUT``: one HTML page of a study dataset (``OUT/report/index.html``).

:mod:`coop_sim.study.analysis` computes what the page shows; this module formats it and fills the
Jinja2 template ``study/templates/report.html`` (every value escaped; the figures are inline SVG
built here with their text escaped, so the page needs no other file). Synthetic data (a virtual
cohort's answers) are marked at the top and the bottom of the page.
"""

from __future__ import annotations

import html
import math
from collections import Counter
from pathlib import Path
from typing import Any

from coop_sim.results import parquet_io
from coop_sim.results.html import render as render_page
from coop_sim.study import analysis, dataset, declared, loader, paper, statistics, videos
from coop_sim.study.analysis import Comparison, Data

TEMPLATES = Path(__file__).parent / "templates"
SYNTHETIC_NOTE = (
    "SYNTHETIC DATA: the answers on this page come from the virtual cohort's response model "
    "(coop_sim.study.responses), not from people; they show the model's assumptions, not anyone's experience."
)


def _f(x: float | None, digits: int = 2, sign: str = "") -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:{sign}.{digits}f}"


def _p(p: float) -> str:
    """A p-value as APA writes it: ``.007``, ``< .001``."""
    if not math.isfinite(p):
        return "-"
    return "< .001" if p < 0.001 else f"{p:.3f}".lstrip("0")


def _test(c: Comparison) -> dict[str, str]:
    t = c.test
    if t is None:
        return {"t": "-", "p": "-", "p_holm": "-", "dz": "-", "wilcoxon": "-"}
    return {
        "t": f"t({t.df}) = {t.t:.2f}", "p": _p(t.p), "p_holm": _p(t.p_holm), "dz": f"{t.dz:.2f} [{t.dz_low:.2f}, {t.dz_high:.2f}]",
        "wilcoxon": _p(t.wilcoxon_p),
    }  # fmt: skip


def _anova(rows: list[analysis.AnovaRow]) -> list[dict[str, Any]]:
    return [
        {"label": r.label, "effect": r.anova.effect, "f": f"F({r.anova.df_num:g}, {r.anova.df_den:g}) = {r.anova.f:.2f}",
         "p": _p(r.anova.p), "p_holm": _p(r.anova.p_holm), "eta": f"{r.anova.partial_eta2:.2f}", "n": r.anova.n}
        for r in rows
    ]  # fmt: skip


def _comparisons(cs: list[Comparison]) -> list[dict[str, Any]]:
    return [
        {
            "label": c.label, "contrast": c.contrast or f"{c.other} - {c.reference}", "effect": c.effect, "reference": c.reference,
            "other": c.other, "mean_reference": _f(c.means[0]), "mean_other": _f(c.means[1]), "difference": c.difference.text(c.unit),
            "n": c.difference.n, **_test(c),
        }
        for c in cs
    ]  # fmt: skip


def _models(models: list[paper.InterventionModel]) -> list[dict[str, Any]]:
    out = []
    for m in models:
        row: dict[str, Any] = {"label": m.label, "model": m.model, "formula": m.formula, "why_not": m.why_not, "terms": [], "fit": ""}
        if m.fit is not None:
            row["terms"] = [
                {"name": t.name, "estimate": f"{_f(t.estimate, 3, '+')} [{_f(t.low, 3, '+')}, {_f(t.high, 3, '+')}]", "se": _f(t.se, 3),
                 "z": _f(t.z), "p": _p(t.p)}
                for t in m.fit.terms
            ]  # fmt: skip
            notes = [] if m.fit.converged else ["did not converge"]
            row["fit"] = (
                f"{m.fit.n_obs} drives of {m.fit.n_groups} participants; variance between participants {m.fit.group_var:.3f}, "
                f"residual {m.fit.residual_var:.3f}" + "".join(f"; {w}" for w in (*notes, *m.fit.warnings))
            )
        out.append(row)
    return out


def paired_svg(data: Data, measure: str, label: str, unit: str) -> str:
    """Each participant's value in each condition, joined by a line (a within-subject plot)."""
    table = analysis.per_participant(data, lambda k: analysis.drive_value(data, k, measure))
    labels = [c.label for c in data.study.conditions]
    values = [v for cs in table.values() for v in cs.values()]
    if not values:
        return f"<p>{html.escape(label)}: no values</p>"
    lo, hi = min(values), max(values)
    hi = hi if hi > lo else lo + 1.0
    w, h, pad = 120 + 160 * len(labels), 260, 40

    def xy(i: int, v: float) -> tuple[float, float]:
        return 80 + 160 * i, h - pad - (v - lo) / (hi - lo) * (h - 2 * pad)

    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" role="img" aria-label="{html.escape(label)}">']
    for cs in table.values():
        pts = [xy(i, cs[c]) for i, c in enumerate(labels) if c in cs]
        if len(pts) > 1:
            parts.append('<polyline fill="none" stroke="#889" points="' + " ".join(f"{x:.1f},{y:.1f}" for x, y in pts) + '"/>')
        parts += [f'<circle cx="{x:.1f}" cy="{y:.1f}" r="3" fill="#246"/>' for x, y in pts]
    for i, c in enumerate(labels):
        parts.append(f'<text x="{xy(i, lo)[0]:.0f}" y="{h - 10}" text-anchor="middle">{html.escape(c)}</text>')
    parts.append(f'<text x="4" y="{pad - 16}">{html.escape(label)} ({html.escape(unit)}), n = {len(table)}</text>')
    parts.append(f'<text x="4" y="{pad:.0f}">{_f(hi)}</text><text x="4" y="{h - pad:.0f}">{_f(lo)}</text></svg>')
    return "".join(parts)


def _participants(data: Data, layout: dataset.StudyLayout) -> list[dict[str, Any]]:
    rows = paper.participant_rows(data)
    have = videos.existing(layout, rows)
    out = []
    for p in rows:
        v = have.get(p.code)
        video = (
            None if v is None else {"href": f"{videos.video_dir(layout).name}/{v.name}", "text": f"drive {v.drive}, press at {v.t_s:.1f} s"}
        )
        presses = [
            f"drive {x.drive} {x.scenario} {x.t_s:.1f} s {x.vehicle or '-'} {x.outcome}"
            + (f" (lead {x.lead_time_s:.1f} s)" if x.lead_time_s is not None else "")
            for x in p.presses
        ]
        ratings = ", ".join(f"{c} {_f(v)}" for c, v in p.ratings)
        out.append({"code": p.code, "group": p.group, "order": p.order, "style": f"{p.style} (synthetic)" if data.participants[p.code].get("synthetic") else p.style, "presses": presses, "ratings": ratings,
                    "video": video})  # fmt: skip
    return out


def _provenance(data: Data, layout: dataset.StudyLayout) -> list[tuple[str, str]]:
    from coop_sim import __version__

    versions = sorted({str(s.get("coop_sim_version")) for s in data.summaries.values()})
    revisions = sorted({str(s.get("git_revision")) for s in data.summaries.values()})
    groups = Counter(int(p["order_group"]) for p in data.participants.values())
    return [
        ("study", f"{data.study.name}: {data.study.title}"),
        ("study file sha256", data.study.file_sha256),
        ("order", f"{data.study.order}; participants per order group: {', '.join(f'{g}: {n}' for g, n in sorted(groups.items()))}"),
        ("participants", str(len(data.participants))),
        ("drives analysed", f"{len(data.drives)} finished, practice excluded"),
        ("coop-sim of the runs", ", ".join(versions)),
        ("git revision of the runs", ", ".join(revisions)),
        ("coop-sim of this report", __version__),
        ("pyarrow", parquet_io.pyarrow_version()),
        ("dataset", str(layout.root)),
    ]


def load(layout: dataset.StudyLayout) -> Data:
    return analysis.load(layout, loader.load(layout.study_file, questionnaire_dir=layout.questionnaire_dir, consent_dir=layout.consent_dir))


def context(layout: dataset.StudyLayout, data: Data) -> dict[str, Any]:
    """What the template shows, formatted."""
    study = data.study
    measures = {"objective": analysis.objective_measures(data), "subjective": analysis.subjective_measures(data)}
    objective = analysis.comparisons(data, measures["objective"])
    subjective = analysis.comparisons(data, measures["subjective"])
    hypothesis = [
        {"group": r.group, "pairs": r.pairs, "decel": r.decel.text("m/s²"), "comfort": r.comfort.text(), "higher": r.higher}
        for r in paper.hypothesis(data)
    ]
    power = [
        {
            "label": r.label,
            "n": r.n,
            "mean_d": _f(r.mean_d),
            "sd_d": _f(r.sd_d),
            "dz": _f(r.dz),
            "n_needed": "-" if r.n_needed is None else r.n_needed,
        }
        for r in analysis.power(objective)
    ]
    hypotheses = [
        {**(_comparisons([r.comparison])[0] if r.comparison is not None else {"difference": "-", "t": "-", "p": "-", "dz": "-", "n": 0}),
         "name": r.hypothesis.name, "text": r.hypothesis.text, "measure": r.hypothesis.measure, "contrast": r.hypothesis.contrast,
         "direction": {"greater": "contrast > 0", "less": "contrast < 0", "two-sided": "contrast != 0"}[r.hypothesis.direction],
         "alpha": f"{r.hypothesis.alpha:g}", "p_holm": _p(r.p_holm), "decision": r.decision}
        for r in declared.declared(data)
    ]  # fmt: skip
    left_out = [f"{code} ({r.get('status')}: {r.get('status_reason') or 'no reason given'})" for code, r in sorted(data.left_out.items())]
    return {
        "study": study, "synthetic": data.synthetic, "declared": hypotheses, "stages": _comparisons(declared.stage_changes(data)),
        "left_out": left_out, "synthetic_note": SYNTHETIC_NOTE, "questionnaires": study.questionnaires,
        "objective": _comparisons(objective), "subjective": _comparisons(subjective),
        "anova_objective": _anova(analysis.anova(data, measures["objective"], objective)),
        "anova_subjective": _anova(analysis.anova(data, measures["subjective"], subjective)), "factorial": statistics.factorial(study),
        "not_compared": analysis.not_compared(data),
        "comfort_scale": ".".join(paper.comfort_scale(study) or ()),
        "families": {"objective": sum(c.test is not None for c in objective), "subjective": sum(c.test is not None for c in subjective)},
        "figures": [paired_svg(data, m, label, unit) for m, label, unit in analysis.OBJECTIVE[:4]],
        "interventions": _models(paper.interventions(data)),
        "hypothesis": hypothesis, "barely_changed_mps": paper.BARELY_CHANGED_MPS, "participants": _participants(data, layout),
        "power": power, "provenance": _provenance(data, layout),
    }  # fmt: skip


def render(layout: dataset.StudyLayout, data: Data) -> str:
    return render_page(TEMPLATES, "report.html", context(layout, data))


def write_report(out: Path, press_videos: int = 0, capture: videos.Capture | None = None) -> Path:
    """Write ``out/report/index.html`` (atomically) and return its path; with ``press_videos``,
    first capture the press videos of that many participants (:mod:`coop_sim.study.videos`)."""
    layout = dataset.StudyLayout(out.resolve())
    if not layout.study_file.exists():
        from coop_sim.contracts.errors import RunDirError

        raise RunDirError(f"{out}: not a study dataset (no protocol/study.toml); give the --out of coop-sim study simulate")
    data = load(layout)
    if press_videos:
        if capture is None:
            raise ValueError("press videos need a capture (coop-sim study report --videos N)")
        videos.capture_presses(layout, paper.participant_rows(data), press_videos, capture)
    index = layout.root / "report" / "index.html"
    index.parent.mkdir(parents=True, exist_ok=True)
    tmp = index.with_name(".index.html.tmp")
    tmp.write_text(render(layout, data))
    tmp.replace(index)
    return index
