"""``[[hypotheses]]`` declared in the study file are tested as declared (measure, contrast,
direction: one-sided where a direction is given) and Holm-adjusted across the declared family;
the loader refuses a measure, contrast or direction the design does not have, naming the field."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from coop_sim.contracts.errors import ScenarioError
from coop_sim.study import analysis, declared, loader
from coop_sim.study.model import Hypothesis
from coop_sim.study.statistics import holm
from tests.unit.test_study_analysis import data

REPO = Path(__file__).resolve().parents[2]


def study_with(tmp_path: Path, hypotheses: str, layers: str = '["on", "off"]'):
    f = tmp_path / "h.toml"
    f.write_text(
        f'name = "h"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated", "cooperative"]\n'
        f'layers = {layers}\n[drives]\nscenarios = ["s2_sports_car"]\n[questionnaires]\nafter_drive = ["comfort"]\n{hypotheses}'
    )
    return loader.load(f)


H = (
    '[[hypotheses]]\nmeasure = "peak_decel_mps2"\ncontrast = "mode"\ndirection = "less"\n'
    '[[hypotheses]]\nname = "layers"\nmeasure = "peak_decel_mps2"\ncontrast = "layers"\ndirection = "greater"\n'
    '[[hypotheses]]\nmeasure = "peak_decel_mps2"\ncontrast = "mode x layers"\ndirection = "two-sided"\n'
)


def test_declared_hypotheses_are_tested_in_their_direction_and_holm_adjusted_together(tmp_path: Path) -> None:
    s = study_with(tmp_path, H)
    assert [h.name for h in s.hypotheses] == ["H1", "layers", "H3"]
    rng = np.random.default_rng(7)
    n = 10
    base = rng.normal(3.0, 0.5, n)
    peak = {
        "automated-layers_on": list(base),
        "automated-layers_off": list(base + rng.normal(0.1, 0.3, n)),
        "cooperative-layers_on": list(base - 0.8 + rng.normal(0, 0.3, n)),
        "cooperative-layers_off": list(base - 0.6 + rng.normal(0, 0.3, n)),
    }
    got = declared.declared(data(s, peak))
    y = {k: np.asarray(v) for k, v in peak.items()}
    mode = (y["cooperative-layers_on"] + y["cooperative-layers_off"] - y["automated-layers_on"] - y["automated-layers_off"]) / 2
    layers = (y["automated-layers_off"] + y["cooperative-layers_off"] - y["automated-layers_on"] - y["cooperative-layers_on"]) / 2
    inter = y["cooperative-layers_off"] - y["automated-layers_off"] - y["cooperative-layers_on"] + y["automated-layers_on"]
    ps = [
        stats.ttest_1samp(mode, 0, alternative="less").pvalue,
        stats.ttest_1samp(layers, 0, alternative="greater").pvalue,
        stats.ttest_1samp(inter, 0).pvalue,
    ]
    assert [r.comparison.test.p for r in got] == pytest.approx(ps, rel=1e-9)
    assert [r.p_holm for r in got] == pytest.approx(holm(ps), rel=1e-9)
    assert got[0].decision == "supported" and got[0].p_holm < 0.05
    assert [r.decision for r in got] == ["supported" if p < 0.05 else "not supported" for p in holm(ps)]


def test_a_hypothesis_against_the_data_is_not_supported(tmp_path: Path) -> None:
    s = study_with(tmp_path, '[[hypotheses]]\nmeasure = "peak_decel_mps2"\ncontrast = "cooperative - automated"\ndirection = "greater"\n',
                   layers='["on"]')  # fmt: skip
    peak = {"automated": [3.0, 3.2, 2.9, 3.1, 3.3], "cooperative": [2.0, 2.1, 2.2, 1.9, 2.4]}
    (r,) = declared.declared(data(s, peak))
    assert r.decision == "not supported" and r.comparison.test.p > 0.99
    s2 = replace(s, hypotheses=(replace(s.hypotheses[0], direction="less"),))
    (r2,) = declared.declared(data(s2, peak))
    assert r2.decision == "supported"


def test_a_hypothesis_nobody_has_data_for_is_not_tested(tmp_path: Path) -> None:
    s = study_with(tmp_path, '[[hypotheses]]\nmeasure = "comfort.comfort"\ncontrast = "mode"\ndirection = "greater"\n')
    peak = {c.label: [3.0, 3.1] for c in s.conditions}
    (r,) = declared.declared(data(s, peak))
    assert r.decision == "not tested" and isinstance(r.hypothesis, Hypothesis)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('[[hypotheses]]\nmeasure = "peak_brake"\ncontrast = "mode"\ndirection = "less"\n', "hypotheses[0].measure: the report compares no measure 'peak_brake'"),
        ('[[hypotheses]]\nmeasure = "comfort.total"\ncontrast = "mode"\ndirection = "less"\n', "hypotheses[0].measure: "),
        ('[[hypotheses]]\nmeasure = "min_ttc_s"\ncontrast = "gui"\ndirection = "less"\n', 'hypotheses[0].contrast: the design has no contrast \'gui\'; use one of "main effect of mode'),
        ('[[hypotheses]]\nmeasure = "min_ttc_s"\ncontrast = "mode"\ndirection = "lower"\n', "hypotheses[0].direction: "),
        ('[[hypotheses]]\nmeasure = "min_ttc_s"\ncontrast = "mode"\ndirection = "less"\nalpha = 0.9\n', "hypotheses[0].alpha: 0.9 is out of range"),
        ('[[hypotheses]]\nmeasure = "min_ttc_s"\ncontrast = "mode"\ndirection = "less"\n' * 2, "hypotheses: two hypotheses have the same name"),
    ],
)  # fmt: skip
def test_bad_hypotheses_name_the_field(tmp_path: Path, text: str, words: str) -> None:
    text = text.replace('direction = "less"\n[[', 'direction = "less"\nname = "same"\n[[') + (
        'name = "same"\n' if text.count("[[") == 2 else ""
    )
    with pytest.raises(ScenarioError) as err:
        study_with(tmp_path, text)
    assert words in str(err.value), str(err.value)


def test_the_measures_a_hypothesis_may_name_are_the_reports() -> None:
    from coop_sim.study.model import OBJECTIVE_MEASURES

    assert tuple(m for m, _, _ in analysis.OBJECTIVE) == OBJECTIVE_MEASURES


def test_the_report_shows_each_declared_hypothesis_with_its_own_holm_p(tmp_path: Path) -> None:
    from coop_sim.study import dataset, report

    s = study_with(tmp_path, H)
    rng = np.random.default_rng(3)
    peak = {c.label: list(rng.normal(3.0 - 0.5 * (c.mode == "cooperative"), 0.3, 8)) for c in s.conditions}
    d = data(s, peak)
    rows = report.context(dataset.StudyLayout(tmp_path / "out"), d)["declared"]
    results = declared.declared(d)
    assert [r["name"] for r in rows] == ["H1", "layers", "H3"]
    assert [r["p_holm"] for r in rows] == [report._p(r.p_holm) for r in results]
    assert [r["decision"] for r in rows] == [r.decision for r in results] and rows[0]["direction"] == "contrast < 0"
    assert rows[0]["t"].startswith("t(7) = ")
