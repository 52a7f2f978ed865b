"""The paper's second question: how a cooperative drive's intervention (its target, timing and
consequence) relates to its ratings, in linear mixed models with the participant as a random
effect. On hand-built drives the model's numbers are statsmodels' formula API's on a table built
here from the same drives; a predictor that is the same in every drive is left out, and a cohort
of one participant has no model, with the reason."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf

from coop_sim.study import analysis, dataset, loader, paper, report

REPO = Path(__file__).resolve().parents[2]


def study(tmp_path: Path):
    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "s"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated", "cooperative"]\n'
        '[drives]\nscenarios = ["s2_sports_car"]\nvariants = [0, 1, 2]\n[questionnaires]\nafter_drive = ["comfort", "nasa_tlx"]\n'
    )
    return loader.load(f)


def cohort(s, participants: int, styles: list[str], seed: int = 3) -> tuple[analysis.Data, pd.DataFrame]:
    """Each participant drives seeds 0-2 in both modes; in a cooperative drive they inject on the
    cut-in (``hit``), on another vehicle (``miss``) or not at all (``none``) by ``styles``; comfort
    and workload answers follow the intervention, with a participant offset and noise. Also the
    table a lab would build by hand: one row per cooperative drive."""
    rng = np.random.default_rng(seed)
    drives, summaries, events, responses, rows = {}, {}, {}, {}, []
    for p in range(participants):
        code, offset = f"P{p + 1:02d}", rng.normal(0, 0.8)
        for seed_ in range(3):
            style = styles[(p + seed_) % len(styles)]
            base = 3.0 + rng.normal(0, 0.3)
            for mode in ("automated", "cooperative"):
                key = (code, 1 + seed_ + 3 * (mode == "cooperative"))
                drives[key] = {"condition": mode, "mode": mode, "layers": "on", "scenario": "s2", "seed": seed_, "repetition": 1}
                ev, lead = [], None
                if mode == "cooperative" and style != "none":
                    lead = float(rng.uniform(0.5, 4.0))
                    ev = [{"t_s": 2.0, "kind": "injection", "vehicle_id": "car" if style == "hit" else "other"}]
                    ev.append({"t_s": 2.0 + lead, "kind": "cut_in_start", "vehicle_id": "car"})
                    lead = lead if style == "hit" else None
                peak = base - (1.0 * (lead is not None) + rng.normal(0, 0.2) if mode == "cooperative" else 0.0)
                summaries[key], events[key] = {"peak_decel_mps2": peak}, ev
                if mode == "cooperative":
                    comfort = int(np.clip(round(4 + offset + 1.2 * (lead is not None) - 0.5 * (peak - base) + rng.normal(0, 0.7)), 1, 7))
                    tlx = int(np.clip(round(9 + 2 * offset - 3 * (lead is not None) + rng.normal(0, 2)), 1, 21))
                    responses[key] = [{"questionnaire": "comfort", "item": 1, "position": comfort, "kind": "scale"}] + [
                        {"questionnaire": "nasa_tlx", "item": i, "position": tlx, "kind": "scale"} for i in range(1, 7)
                    ]
                    rows.append({"participant": code, "comfort": comfort, "tlx": 5.0 * (tlx - 1), "hit": float(style == "hit"),
                                 "miss": float(style == "miss"), "brake": peak - summaries[(code, 1 + seed_)]["peak_decel_mps2"],
                                 "lead": lead})  # fmt: skip
    people = {k[0]: {"order_group": 0, "order": "", "style": None} for k in drives}
    return analysis.Data(s, drives, summaries, events, responses, people, {}, True), pd.DataFrame(rows)


def by_formula(frame: pd.DataFrame, formula: str):
    return smf.mixedlm(formula, frame, groups=frame["participant"]).fit(reml=True)


def test_the_models_are_statsmodels_mixedlm_on_the_drives(tmp_path: Path) -> None:
    data, frame = cohort(study(tmp_path), 10, ["hit", "miss", "none", "hit"])
    models = {(m.measure, m.model): m for m in paper.interventions(data)}
    assert set(models) == {(r, m) for r in ("comfort.comfort", "nasa_tlx.raw_tlx") for m in ("target and consequence", "timing")}
    for measure, column in (("comfort.comfort", "comfort"), ("nasa_tlx.raw_tlx", "tlx")):
        target = models[measure, "target and consequence"]
        assert target.formula == f"{measure} ~ 1 + injected on a cut-in + injected otherwise + braking change + (1 | participant)"
        ref = by_formula(frame, f"{column} ~ hit + miss + brake")
        got = {t.name: t for t in target.fit.terms}
        for name, col in (("intercept", "Intercept"), (paper.ON_CUT_IN, "hit"), (paper.OTHERWISE, "miss"), (paper.BRAKING_CHANGE, "brake")):
            assert got[name].estimate == pytest.approx(ref.fe_params[col], rel=1e-6)
            assert got[name].se == pytest.approx(ref.bse_fe[col], rel=1e-5) and got[name].p == pytest.approx(ref.pvalues[col], rel=1e-4)
            assert (got[name].low, got[name].high) == pytest.approx(tuple(ref.conf_int().loc[col]), rel=1e-5)
        assert target.fit.group_var == pytest.approx(float(ref.cov_re.iloc[0, 0]), rel=1e-5)
        assert (target.fit.n_obs, target.fit.n_groups) == (30, 10)
        timing = models[measure, "timing"]
        timed = frame.dropna(subset=["lead"])
        ref = by_formula(timed, f"{column} ~ lead")
        slope = next(t for t in timing.fit.terms if t.name == paper.LEAD_TIME)
        assert slope.estimate == pytest.approx(ref.fe_params["lead"], rel=1e-6) and slope.p == pytest.approx(ref.pvalues["lead"], rel=1e-4)
        assert timing.fit.n_obs == len(timed)


def test_a_predictor_the_same_in_every_drive_is_left_out_and_one_participant_has_no_model(tmp_path: Path) -> None:
    data, frame = cohort(study(tmp_path), 6, ["hit", "none"])
    target = next(m for m in paper.interventions(data) if m.model == "target and consequence" and m.measure == "comfort.comfort")
    assert target.why_not == "left out, the same in every drive: injected otherwise"
    assert [t.name for t in target.fit.terms] == ["intercept", paper.ON_CUT_IN, paper.BRAKING_CHANGE]
    ref = by_formula(frame, "comfort ~ hit + brake")
    assert target.fit.terms[1].estimate == pytest.approx(ref.fe_params["hit"], rel=1e-6)
    one, _ = cohort(study(tmp_path), 1, ["hit", "miss", "none"])
    for m in paper.interventions(one):
        assert m.fit is None and m.why_not.endswith("of 1 participant(s): a random intercept needs two or more"), m.why_not
    page = report.render(dataset.StudyLayout(tmp_path / "out"), one)  # the page says why, and renders
    assert page.count("a random intercept needs two or more") == 4


def test_the_overall_scores_are_the_ones_of_every_item() -> None:
    s = loader.load("mode_layers")
    assert [paper.overall(s.questionnaire(n)) for n in ("comfort", "nasa_tlx", "jian_trust", "ssq")] == [
        ("comfort",), ("raw_tlx",), ("trust",), ("total",)
    ]  # fmt: skip
    assert paper.ratings(s) == [("comfort.comfort", "comfort", "comfort"), ("nasa_tlx.raw_tlx", "nasa_tlx", "raw_tlx")]
