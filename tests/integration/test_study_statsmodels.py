"""``coop-sim study simulate`` + ``study report`` on the shipped 2 x 2 (``studies/mode_layers.toml``,
mode x layers, four virtual participants: one Williams square), and the report's numbers recomputed
here from the dataset's tables (pyarrow, pandas) with statsmodels and scipy, never through
``coop_sim.study``: the repeated-measures ANOVA (AnovaRM: both main effects and the interaction),
the paired tests of every contrast (statsmodels' one-sample t of the contrast values, Wilcoxon,
dz with its noncentral-t interval), Holm across each table's family and across the declared
hypotheses (multipletests), the power table (TTestPower), and the paper's two analyses: the
comfort hypothesis' pairs and the interventions-vs-ratings mixed models (MixedLM). Each number is
compared as the page prints it."""

from __future__ import annotations

import html
import math
import re
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.stats.anova import AnovaRM
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.power import TTestPower
from statsmodels.stats.weightstats import DescrStatsW

REPO = Path(__file__).resolve().parents[2]
CLI = [sys.executable, "-m", "coop_sim.apps.cli"]
#: The objective measures the report compares (summary columns; the lead time has no automated value).
OBJECTIVE = {"peak_decel_mps2": "peak braking", "peak_jerk_mps3": "peak jerk", "rms_jerk_mps3": "RMS jerk",
             "min_ttc_s": "minimum TTC", "interventions": "interventions taken"}  # fmt: skip
MAIN_MODE = "main effect of mode: cooperative - automated (mean over layers)"
#: Each contrast of the 2 x 2: its name on the page, the ANOVA effect it is, its weights per cell.
CONTRASTS = (
    (MAIN_MODE, "mode", {("cooperative", "on"): 0.5, ("cooperative", "off"): 0.5, ("automated", "on"): -0.5, ("automated", "off"): -0.5}),
    ("main effect of layers: off - on (mean over modes)", "layers",
     {("automated", "off"): 0.5, ("cooperative", "off"): 0.5, ("automated", "on"): -0.5, ("cooperative", "on"): -0.5}),
    ("interaction mode x layers: (cooperative - automated) with layers off minus with layers on", "mode x layers",
     {("cooperative", "off"): 1.0, ("automated", "off"): -1.0, ("cooperative", "on"): -1.0, ("automated", "on"): 1.0}),
    ("simple effect of mode with layers on: cooperative-layers_on - automated-layers_on", "",
     {("cooperative", "on"): 1.0, ("automated", "on"): -1.0}),
    ("simple effect of mode with layers off: cooperative-layers_off - automated-layers_off", "",
     {("cooperative", "off"): 1.0, ("automated", "off"): -1.0}),
)  # fmt: skip


def p_text(p: float) -> str:
    return "-" if not math.isfinite(p) else "< .001" if p < 0.001 else f"{p:.3f}".lstrip("0")


def table(out: Path, name: str) -> pd.DataFrame:
    return pd.DataFrame(ds.dataset(out / name, format="parquet", partitioning="hive").to_table().to_pylist())


class Page:
    """The report's sections: heading text -> the rows (cell texts) of the tables below it, and
    its text, up to the next heading."""

    def __init__(self, page: str) -> None:
        self.rows: dict[str, list[list[str]]] = {}
        self.text: dict[str, str] = {}
        parts = re.split(r"<h[23][^>]*>(.*?)</h[23]>", page, flags=re.S)
        for head, body in zip(parts[1::2], parts[2::2], strict=True):
            name = plain(head)
            rows = re.findall(r"<tr>(.*?)</tr>", re.sub(r"<thead>.*?</thead>", "", body, flags=re.S), flags=re.S)
            self.rows[name] = [[plain(c) for c in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", r, flags=re.S)] for r in rows]
            self.text[name] = plain(body)

    def __getitem__(self, name: str) -> list[list[str]]:
        return self.rows[name]


def plain(fragment: str) -> str:
    return html.unescape(re.sub(r"<[^>]+>", "", fragment)).strip()


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> tuple[Path, Page]:
    out = tmp_path_factory.mktemp("mode_layers") / "out"
    done = subprocess.run([*CLI, "study", "simulate", "studies/mode_layers.toml", "--participants", "4", "--out", str(out), "--jobs", "2"],
                          capture_output=True, text=True, cwd=REPO, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    rep = subprocess.run([*CLI, "study", "report", str(out)], capture_output=True, text=True, cwd=REPO, timeout=300)
    assert rep.returncode == 0, rep.stdout + rep.stderr
    assert "Warning" not in rep.stderr, rep.stderr
    return out, Page((out / "report" / "index.html").read_text())


def drives(out: Path) -> pd.DataFrame:
    """The analysed drives: done, not the practice, of participants the report analyses."""
    people = table(out, "participants")
    assert len(people) == 4 and people["analysed"].all()
    d = table(out, "drives")
    return d[(d["status"] == "done") & ~d["practice"].astype(bool)]


def objective_values(out: Path) -> pd.DataFrame:
    s = table(out, "summary")
    return drives(out).merge(s[["participant", "drive", *OBJECTIVE]], on=["participant", "drive"])


def score_values(out: Path) -> pd.DataFrame:
    """Per drive the comfort score and the raw TLX (the mean of its six items' scores)."""
    r = table(out, "responses")
    comfort = r[r["questionnaire"] == "comfort"].groupby(["participant", "drive"])["score"].mean().rename("comfort.comfort")
    tlx = r[r["questionnaire"] == "nasa_tlx"].groupby(["participant", "drive"])["score"].mean().rename("nasa_tlx.raw_tlx")
    return drives(out).merge(pd.concat([comfort, tlx], axis=1).reset_index(), on=["participant", "drive"])


def cells(values: pd.DataFrame, measure: str) -> dict[str, dict[tuple[str, str], float]]:
    """participant -> (mode, layers) -> the mean of their drives in that cell."""
    v = values.dropna(subset=[measure]).groupby(["participant", "mode", "layers"])[measure].mean()
    out: dict[str, dict[tuple[str, str], float]] = {}
    for (p, m, lay), x in v.items():
        out.setdefault(p, {})[(m, lay)] = float(x)
    return out


def contrast_values(cs: dict[str, dict[tuple[str, str], float]], weights: dict) -> np.ndarray:
    return np.array([sum(w * c[k] for k, w in weights.items()) for c in cs.values() if weights.keys() <= c.keys()])


def varies(d: np.ndarray) -> bool:
    return d.size >= 2 and float(np.ptp(d)) > 1e-12


def dz_interval(d: np.ndarray) -> tuple[float, float]:
    """dz's 95 % interval: statsmodels' interval of the t's noncentrality, over sqrt(n)."""
    from statsmodels.stats.effect_size import _noncentrality_t

    n = d.size
    low, high = _noncentrality_t(d.mean() / d.std(ddof=1) * math.sqrt(n), n - 1).confint
    return low / math.sqrt(n), high / math.sqrt(n)


def expected_tests(cs: dict, weights: dict, alternative: str = "two-sided") -> dict[str, str] | None:
    d = contrast_values(cs, weights)
    if not varies(d):
        return None
    t, p, df = DescrStatsW(d).ttest_mean(0.0, alternative=alternative)
    dz = d.mean() / d.std(ddof=1)
    low, high = dz_interval(d)
    return {"t": f"t({int(df)}) = {t:.2f}", "p": p_text(float(p)), "p_raw": float(p), "dz": f"{dz:.2f} [{low:.2f}, {high:.2f}]",
            "wilcoxon": p_text(float(stats.wilcoxon(d).pvalue)), "n": str(d.size)}  # fmt: skip


def rm_anova(cs: dict) -> pd.DataFrame:
    full = {p: c for p, c in cs.items() if len(c) == 4}
    frame = pd.DataFrame([{"participant": p, "mode": m, "layers": lay, "y": v} for p, c in full.items() for (m, lay), v in c.items()])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return AnovaRM(frame, "y", "participant", within=["mode", "layers"]).fit().anova_table


def test_the_anova_table_is_statsmodels_anovarm(study) -> None:
    out, page = study
    values = objective_values(out)
    rows = page["Repeated-measures ANOVA (mode x layers) of the objective measures"]
    want, ps = [], []
    for measure, label in OBJECTIVE.items():
        cs = cells(values, measure)
        anova = rm_anova(cs)
        for _, effect, weights in CONTRASTS[:3]:
            if not varies(contrast_values(cs, weights)):
                continue  # an effect that does not vary is not tested (here: the layers, which change no trajectory)
            r = anova.loc[{"mode x layers": "mode:layers"}.get(effect, effect)]
            f, df1, df2 = float(r["F Value"]), float(r["Num DF"]), float(r["Den DF"])
            want.append([label, effect, f"F({df1:g}, {df2:g}) = {f:.2f}", p_text(float(r["Pr > F"])), "?", f"{f / (f + df2):.2f}",
                         str(sum(len(c) == 4 for c in cs.values()))])  # fmt: skip
            ps.append(float(r["Pr > F"]))
    for row, p in zip(want, multipletests(ps, method="holm")[1], strict=True):
        row[4] = p_text(float(p))
    assert rows == want
    assert {r[1] for r in rows} == {"mode"}, "in the objective measures only the mode acts: the layers change no trajectory"
    # the questionnaire scores: both main effects and the interaction, as AnovaRM has them
    scores = score_values(out)
    got = {(r[0], r[1]): r for r in page["Repeated-measures ANOVA (mode x layers) of the questionnaire scores"]}
    for measure, label in (("comfort.comfort", "Comfort: comfort (higher is better)"),
                           ("nasa_tlx.raw_tlx", "Workload (raw NASA-TLX): raw_tlx (higher is worse)")):  # fmt: skip
        anova = rm_anova(cells(scores, measure))
        for effect, name in (("mode", "mode"), ("layers", "layers"), ("mode x layers", "mode:layers")):
            r = anova.loc[name]
            assert got[label, effect][2:4] == [f"F(1, 3) = {float(r['F Value']):.2f}", p_text(float(r["Pr > F"]))], (label, effect)


def test_the_paired_tests_and_their_holm_family_are_statsmodels_and_scipys(study) -> None:
    out, page = study
    values = objective_values(out)
    rows = page["Objective measures, within subjects"]
    got = {(r[0], r[1]): r for r in rows}
    want, ps = {}, []
    for measure, label in OBJECTIVE.items():
        cs = cells(values, measure)
        for name, _, weights in CONTRASTS:
            e = expected_tests(cs, weights)
            assert (label, name) in got, (label, name)
            if e is None:
                assert got[label, name][5:10] == ["-"] * 5, "no spread, no test"
                continue
            want[label, name] = e
            ps.append(e["p_raw"])
    for key, p in zip(want, multipletests(ps, method="holm")[1], strict=True):
        e, r = want[key], got[key]
        assert [r[5], r[6], r[7], r[8], r[9], r[10]] == [e["t"], e["p"], p_text(float(p)), e["dz"], e["wilcoxon"], e["n"]], key
    assert len(want) >= 8, "the mode contrasts of five measures are tested"


def test_the_declared_hypotheses_are_one_sided_tests_holm_adjusted_together(study) -> None:
    out, page = study
    objective, scores = objective_values(out), score_values(out)
    weights = {name: w for name, _, w in CONTRASTS}
    declared = (  # mode_layers.toml's [[hypotheses]]
        ("H1", scores, "comfort.comfort", MAIN_MODE, "larger"),
        ("H2", objective, "peak_decel_mps2", MAIN_MODE, "smaller"),
        ("H3", scores, "nasa_tlx.raw_tlx", MAIN_MODE, "smaller"),
        ("H4", scores, "comfort.comfort", CONTRASTS[2][0], "two-sided"),
    )
    expected = [expected_tests(cells(v, m), weights[c], alt) for _, v, m, c, alt in declared]
    holm = multipletests([e["p_raw"] for e in expected], method="holm")[1]
    rows = page["Declared hypotheses"]
    assert [r[0].split(":")[0] for r in rows] == ["H1", "H2", "H3", "H4"]
    for r, e, p, (_, _, m, c, _) in zip(rows, expected, holm, declared, strict=True):
        assert (r[1], r[2], r[5], r[6], r[7], r[9], r[10]) == (m, c, e["t"], e["p"], p_text(float(p)), e["dz"], e["n"]), r
        assert r[11] == ("supported" if p < 0.05 else "not supported")


def test_the_power_table_is_statsmodels_ttestpower(study) -> None:
    out, page = study
    cs = cells(objective_values(out), "peak_decel_mps2")
    rows = {r[0]: r for r in page["Power"]}
    for name, _, weights in CONTRASTS:
        d = contrast_values(cs, weights)
        row = rows[f"peak braking: {name}"]
        if not varies(d):
            assert row[4:] == ["-", "-"]
            continue
        dz = d.mean() / d.std(ddof=1)
        n = TTestPower().solve_power(effect_size=abs(dz), alpha=0.05, power=0.8, alternative="two-sided")
        assert row[1:] == [str(d.size), f"{d.mean():.2f}", f"{d.std(ddof=1):.2f}", f"{dz:.2f}", str(max(2, math.ceil(n)))], row


def interventions(out: Path) -> pd.DataFrame:
    """Per cooperative drive with an automated pair (same participant, scenario, seed, repetition,
    layers): its ratings, whether an injection was followed by its vehicle's cut-in, the change of
    peak braking against the pair, and the first such injection's lead time."""
    values = objective_values(out).merge(score_values(out)[["participant", "drive", "comfort.comfort", "nasa_tlx.raw_tlx"]],
                                         on=["participant", "drive"])  # fmt: skip
    events = table(out, "events")
    pair = ["participant", "scenario", "seed", "repetition", "layers"]
    joined = values[values["mode"] == "cooperative"].merge(values[values["mode"] == "automated"][[*pair, "peak_decel_mps2"]], on=pair,
                                                           suffixes=("", "_automated"))  # fmt: skip
    rows = []
    for _, d in joined.iterrows():
        ev = events[(events["participant"] == d["participant"]) & (events["drive"] == d["drive"])].sort_values("t_s")
        cuts = ev[ev["kind"] == "cut_in_start"]
        leads = [float(cuts[(cuts["vehicle_id"] == i["vehicle_id"]) & (cuts["t_s"] >= i["t_s"])]["t_s"].min() - i["t_s"])
                 for _, i in ev[ev["kind"] == "injection"].iterrows()]  # fmt: skip
        hits = [x for x in leads if math.isfinite(x)]
        rows.append({"participant": d["participant"], "comfort": d["comfort.comfort"], "tlx": d["nasa_tlx.raw_tlx"],
                     "hit": float(bool(hits)), "miss": float(bool(leads) and not hits),
                     "brake": d["peak_decel_mps2"] - d["peak_decel_mps2_automated"], "lead": hits[0] if hits else math.nan})  # fmt: skip
    return pd.DataFrame(rows)


def test_the_paper_analyses_are_statsmodels_mixedlm_and_the_pairs(study) -> None:
    out, page = study
    frame = interventions(out)
    assert len(frame) == 4 * 4, "four cooperative drives per participant, each with its automated pair"
    fitted = 0
    for label, column in (
        ("Comfort: comfort (higher is better)", "comfort"),
        ("Workload (raw NASA-TLX): raw_tlx (higher is worse)", "tlx"),
    ):
        for model, rows, terms in (
            ("target and consequence", frame, ["hit", "miss", "brake"]),
            ("timing", frame.dropna(subset=["lead"]), ["lead"]),
        ):
            terms = [t for t in terms if rows[t].nunique() > 1]
            with warnings.catch_warnings(record=True) as caught, np.errstate(invalid="ignore"):
                warnings.simplefilter("always")
                fit = smf.mixedlm(f"{column} ~ {' + '.join(terms)}", rows, groups=rows["participant"]).fit(reml=True)
                fe = fit.fe_params.index
                table_ = list(
                    zip(fit.fe_params, fit.conf_int().loc[fe].to_numpy(), fit.bse_fe, fit.tvalues[fe], fit.pvalues[fe], strict=True)
                )
            shown = page[f"{label}: {model}"]
            said = "; ".join(dict.fromkeys(str(w.message).strip().splitlines()[0].rstrip(".") for w in caught))
            assert said in page.text[f"{label}: {model}"], "what statsmodels warned is on the page"
            if not fit.converged:
                continue  # the optimiser's failure is said on the page; where it stopped is not compared
            fitted += 1
            want = [[f"{b:+.3f} [{lo:+.3f}, {hi:+.3f}]", f"{se:.3f}", f"{z:.2f}", p_text(float(p))] for b, (lo, hi), se, z, p in table_]
            assert [r[1:] for r in shown] == want, (label, model)
    assert fitted >= 3, "the models that converge (on the boundary too) are compared"
    # the comfort hypothesis: each cooperative drive against its automated pair, split by the largest speed difference
    ego = table(out, "ego")[["participant", "drive", "step", "speed_mps"]]
    values = score_values(out)
    pair = ["participant", "scenario", "seed", "repetition", "layers"]
    joined = values[values["mode"] == "cooperative"].merge(values[values["mode"] == "automated"], on=pair, suffixes=("_c", "_a"))
    groups = {"barely changed": 0, "changed": 0}
    for _, d in joined.iterrows():
        vc = ego[(ego["participant"] == d["participant"]) & (ego["drive"] == d["drive_c"])].set_index("step")["speed_mps"]
        va = ego[(ego["participant"] == d["participant"]) & (ego["drive"] == d["drive_a"])].set_index("step")["speed_mps"]
        groups["barely changed" if (vc - va).dropna().abs().max() <= 0.5 else "changed"] += 1
    assert {r[0]: int(r[1]) for r in page["The paper's hypothesis"]} == groups
