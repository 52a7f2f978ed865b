"""The analysis the design calls for, on hand-built study data: the 2 x 2's main effects and
interaction as a repeated-measures ANOVA computed from its sums of squares, paired tests as scipy
computes them, Holm's adjustment, power rows named by measure and contrast, and lead times not
compared against a condition without interventions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from coop_sim.study import analysis, loader, paper

REPO = Path(__file__).resolve().parents[2]


def study(tmp_path: Path, layers: str = '["on", "off"]'):
    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "s"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n[factors]\nmode = ["automated", "cooperative"]\n'
        f'layers = {layers}\n[drives]\nscenarios = ["s2_sports_car"]\n[questionnaires]\nafter_drive = ["comfort"]\n'
    )
    return loader.load(f)


def data(s, peak: dict[str, list[float]], leads: dict[str, list[float]] | None = None) -> analysis.Data:
    """One drive per participant and condition with the given peak braking (and lead times)."""
    drives, summaries, events = {}, {}, {}
    for c_i, c in enumerate(s.conditions):
        for p_i, v in enumerate(peak[c.label]):
            key = (f"P{p_i + 1:02d}", c_i + 1)
            drives[key] = {"condition": c.label, "mode": c.mode, "layers": c.layers, "scenario": "s2", "seed": p_i, "repetition": 1}
            summaries[key] = {"peak_decel_mps2": v}
            lead = (leads or {}).get(c.label)
            if lead:
                events[key] = [
                    {"t_s": 1.0, "kind": "injection", "vehicle_id": "x"},
                    {"t_s": 1.0 + lead[p_i], "kind": "cut_in_start", "vehicle_id": "x"},
                ]
    people = {k[0]: {"order_group": 0, "order": "", "style": None} for k in drives}
    return analysis.Data(s, drives, summaries, events, {}, people, {}, True)


def rm_anova_2x2(y: np.ndarray) -> dict[str, tuple[float, float]]:
    """F and p of a 2 x 2 within-subject ANOVA from its sums of squares; y[subject, a, b]."""
    n = y.shape[0]
    grand = y.mean()
    out = {}
    m_s, m_a, m_b = y.mean(axis=(1, 2)), y.mean(axis=(0, 2)), y.mean(axis=(0, 1))
    m_sa, m_sb, m_ab = y.mean(axis=2), y.mean(axis=1), y.mean(axis=0)
    ss_a = 2 * n * ((m_a - grand) ** 2).sum()
    ss_b = 2 * n * ((m_b - grand) ** 2).sum()
    ss_ab = n * ((m_ab - m_a[:, None] - m_b[None, :] + grand) ** 2).sum()
    ss_sa = 2 * ((m_sa - m_s[:, None] - m_a[None, :] + grand) ** 2).sum()
    ss_sb = 2 * ((m_sb - m_s[:, None] - m_b[None, :] + grand) ** 2).sum()
    res = y - m_sa[:, :, None] - m_sb[:, None, :] - m_ab[None] + m_s[:, None, None] + m_a[None, :, None] + m_b[None, None, :] - grand
    ss_sab = (res**2).sum()
    for name, ss, err in (("mode", ss_a, ss_sa), ("layers", ss_b, ss_sb), ("mode x layers", ss_ab, ss_sab)):
        f = ss / (err / (n - 1))
        out[name] = (f, float(stats.f.sf(f, 1, n - 1)))
    return out


def test_the_2x2_gives_main_effects_and_interaction_as_the_rm_anova(tmp_path: Path) -> None:
    s = study(tmp_path)
    rng = np.random.default_rng(7)
    n = 12
    y = rng.normal(3.0, 0.5, (n, 2, 2)) + rng.normal(0, 0.6, (n, 1, 1))
    y[:, 1, :] -= 0.6  # cooperative brakes less
    y[:, 1, 1] += 0.4  # ... but less so without the layers
    label = {(m, lay): c.label for c in s.conditions for m, lay in [(c.mode, c.layers)]}
    peak = {label[m, lay]: list(y[:, i, j]) for i, m in enumerate(("automated", "cooperative")) for j, lay in enumerate(("on", "off"))}
    d = data(s, peak)
    rows = analysis.objective(d)
    peak_rows = [r for r in rows if r.measure == "peak_decel_mps2"]
    effects = {r.effect: r for r in peak_rows if r.effect}
    table = {r.anova.effect: r.anova for r in analysis.anova(d, analysis.objective_measures(d), rows) if r.measure == "peak_decel_mps2"}
    expected = rm_anova_2x2(y)
    assert set(effects) == set(expected) == set(table)
    for name, (f, p) in expected.items():
        # statsmodels' AnovaRM, the sums of squares, and the contrast's t squared agree
        assert table[name].f == pytest.approx(f, rel=1e-9) and table[name].p == pytest.approx(p, rel=1e-9)
        assert (table[name].df_num, table[name].df_den, table[name].n) == (1, n - 1, n)
        assert effects[name].test.t ** 2 == pytest.approx(f, rel=1e-9) and effects[name].test.p == pytest.approx(p, rel=1e-9)
        assert effects[name].test.df == n - 1
        assert table[name].partial_eta2 == pytest.approx(f / (f + n - 1))
    # a simple effect is the paired t-test of its two conditions
    simple = next(r for r in peak_rows if r.contrast.startswith("simple effect of mode with layers on"))
    ref = stats.ttest_rel(y[:, 1, 0], y[:, 0, 0])
    assert simple.test.t == pytest.approx(ref.statistic) and simple.test.p == pytest.approx(ref.pvalue)
    assert simple.test.wilcoxon_p == pytest.approx(stats.wilcoxon(y[:, 1, 0] - y[:, 0, 0]).pvalue)
    d = y[:, 1, 0] - y[:, 0, 0]
    assert simple.test.dz == pytest.approx(d.mean() / d.std(ddof=1))
    # dz's interval: the noncentralities at which the observed t is the 97.5th and 2.5th percentile
    t = simple.test.dz * np.sqrt(n)
    assert stats.nct.cdf(t, n - 1, simple.test.dz_low * np.sqrt(n)) == pytest.approx(0.975)
    assert stats.nct.cdf(t, n - 1, simple.test.dz_high * np.sqrt(n)) == pytest.approx(0.025)
    assert simple.test.dz_low < simple.test.dz < simple.test.dz_high
    # Holm across the family of tested contrasts
    ps = [r.test.p for r in rows if r.test is not None]
    order = np.argsort(ps)
    m = len(ps)
    holm = np.minimum(1, np.maximum.accumulate([(m - i) * ps[j] for i, j in enumerate(order)]))
    got = [r.test.p_holm for r in rows if r.test is not None]
    assert [got[j] for j in order] == pytest.approx(list(holm))
    # power rows say which contrast they are about
    labels = [r.label for r in analysis.power(peak_rows)]
    assert len(set(labels)) == len(labels) == 5 and all(label.startswith("peak braking: ") for label in labels)


def test_lead_times_are_compared_only_between_conditions_with_interventions(tmp_path: Path) -> None:
    s = study(tmp_path, '["on"]')
    peak = {"automated": [3.0, 3.5, 2.8], "cooperative": [2.0, 2.9, 2.5]}
    d = data(s, peak, leads={"cooperative": [1.2, 0.8, 1.5]})
    rows = analysis.objective(d)
    assert not [r for r in rows if r.measure == "lead_time_s"], "no lead time in automated drives: nothing to pair"
    assert any("intervention lead time" in n and "values only in cooperative" in n for n in analysis.not_compared(d))
    ref = stats.ttest_rel(peak["cooperative"], peak["automated"])
    r = next(r for r in rows if r.measure == "peak_decel_mps2")
    assert r.contrast == "cooperative - automated" and (r.test.t, r.test.df, r.test.p) == pytest.approx((ref.statistic, 2, ref.pvalue))


def test_the_comfort_hypothesis_reads_the_construct_not_a_file_name(tmp_path: Path) -> None:
    s = study(tmp_path)
    assert paper.comfort_scale(s) == ("comfort", "comfort")
    qdir = tmp_path / "q"
    qdir.mkdir()
    text = (REPO / "studies" / "questionnaires" / "comfort.toml").read_text().replace('name = "comfort"', 'name = "wohlbefinden"')
    (qdir / "wohlbefinden.toml").write_text(text)
    f = tmp_path / "t.toml"
    f.write_text(
        f'name = "t"\nquestionnaire_dir = "{qdir}"\n[factors]\nmode = ["automated", "cooperative"]\n'
        '[drives]\nscenarios = ["s2_sports_car"]\n[questionnaires]\nafter_drive = ["wohlbefinden"]\n'
    )
    assert paper.comfort_scale(loader.load(f)) == ("wohlbefinden", "comfort")


def test_a_factor_that_changes_nothing_is_not_tested_on_rounding_noise(tmp_path: Path) -> None:
    """Three drives per condition whose values are the same with layers on and off, in another
    order (the layers change no trajectory): the layers contrast is exactly zero, so it has no
    test, not a t of float rounding."""
    s = study(tmp_path)
    rng = np.random.default_rng(11)
    drives, summaries = {}, {}
    for p in range(6):
        coop = [float(rng.normal(0.6, 0.2)), 1e-3, 0.7]
        for c_i, c in enumerate(s.conditions):
            values = [0.1, 0.2, 0.3] if c.mode == "automated" else coop
            for rep, v in enumerate(values if c.layers == "on" else values[::-1]):
                key = (f"P{p:02d}", 3 * c_i + rep + 1)
                drives[key] = {"condition": c.label, "mode": c.mode, "layers": c.layers, "scenario": "s2", "seed": p, "repetition": rep}
                summaries[key] = {"rms_jerk_mps3": v}
    people = {k[0]: {"order_group": 0, "order": "", "style": None} for k in drives}
    data = analysis.Data(s, drives, summaries, {}, {}, people, {}, True)
    rows = analysis.compare(data, lambda k: analysis.drive_value(data, k, "rms_jerk_mps3"), "rms_jerk_mps3", "RMS jerk", "")
    layers = next(r for r in rows if r.effect == "layers")
    assert set(layers.difference.differences) == {0.0} and layers.test is None
    assert next(r for r in rows if r.effect == "mode").test is not None
    measure = analysis.Measure("rms_jerk_mps3", "RMS jerk", "", lambda k: analysis.drive_value(data, k, "rms_jerk_mps3"))
    assert [r.anova.effect for r in analysis.anova(data, [measure], rows)] == ["mode"], "nor is it in the ANOVA table"


def test_holm_leaves_untested_contrasts_out_of_the_family() -> None:
    """statsmodels' multipletests (Holm) over the finite p-values only; the NaN of an untested
    contrast stays NaN and does not count in the family's size."""
    from statsmodels.stats.multitest import multipletests

    from coop_sim.study.statistics import holm

    ps = [0.01, float("nan"), 0.04, 0.03, 0.2]
    got = holm(ps)
    want = multipletests([0.01, 0.04, 0.03, 0.2], method="holm")[1]
    assert np.isnan(got[1]) and [got[i] for i in (0, 2, 3, 4)] == pytest.approx(list(want))
    assert got[0] == pytest.approx(0.04) and got[2] == pytest.approx(0.09) and got[3] == pytest.approx(0.09), "by hand: 4p, 3p, max(2p, .)"
    assert holm([]) == [] and np.isnan(holm([float("nan")])[0])


@pytest.mark.parametrize("dz", [0.2, 0.5, -0.8, 1.5, 10.5, 40.0])
def test_participants_needed_is_the_paired_t_tests_power(dz: float) -> None:
    """The power table's n: the fewest participants whose two-sided paired t-test at alpha 0.05
    has 80 % power, by the noncentral t (scipy) and by statsmodels' TTestPower."""
    from statsmodels.stats.power import TTestPower

    from coop_sim.study.statistics import participants_needed

    def power(n: int) -> float:  # P(|T| > t_crit) under the noncentral t of n participants
        df, nc = n - 1, abs(dz) * np.sqrt(n)
        crit = stats.t.ppf(0.975, df)
        return float(np.nansum([stats.nct.sf(crit, df, nc), stats.nct.cdf(-crit, df, nc)]))  # the lower tail: NaN where it is ~0

    n = participants_needed(dz)
    assert n is not None and power(n) >= 0.8 and (n == 2 or power(n - 1) < 0.8)
    if abs(dz) < 5:  # statsmodels' power is NaN for a large dz (scipy's lower tail), so only here
        assert (
            TTestPower().power(effect_size=abs(dz), nobs=n, alpha=0.05)
            >= 0.8
            > TTestPower().power(effect_size=abs(dz), nobs=n - 1, alpha=0.05)
        )
    assert participants_needed(0.0) is None and participants_needed(float("nan")) is None
