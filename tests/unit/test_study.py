"""Study files, their Latin squares and schedules, questionnaire scoring as the sources say, the
response model and the power formula: logic on the shipped files and hand-built values."""

from __future__ import annotations

import itertools
import math
from collections import Counter
from pathlib import Path

import pytest

from coop_sim.contracts.errors import ScenarioError
from coop_sim.evaluation.tables import bootstrap_mean
from coop_sim.study import dataset, design, loader, questionnaires, responses, session
from coop_sim.study.analysis import Comparison, power

REPO = Path(__file__).resolve().parents[2]
QDIR = REPO / "studies" / "questionnaires"


def pairs_adjacent(rows: list[list[int]]) -> Counter:
    return Counter((a, b) for row in rows for a, b in itertools.pairwise(row))


@pytest.mark.parametrize("n", [2, 4, 6, 8])
def test_williams_even_balances_first_order_carry_over(n: int) -> None:
    rows = design.williams(n)
    assert len(rows) == n and all(sorted(r) == list(range(n)) for r in rows)
    assert all(sorted(col) == list(range(n)) for col in zip(*rows, strict=True)), "each condition once per position"
    counts = pairs_adjacent(rows)
    assert set(counts) == {(a, b) for a in range(n) for b in range(n) if a != b} and set(counts.values()) == {1}


@pytest.mark.parametrize("n", [3, 5])
def test_williams_odd_needs_the_mirror_and_then_balances(n: int) -> None:
    rows = design.williams(n)
    assert len(rows) == 2 * n
    counts = pairs_adjacent(rows)
    assert len(counts) == n * (n - 1) and set(counts.values()) == {2}
    assert all(Counter(col) == Counter({c: 2 for c in range(n)}) for col in zip(*rows, strict=True))


def test_paper_pilot_loads_and_a_cohort_of_four_is_balanced() -> None:
    study = loader.load(REPO / "studies" / "paper_pilot.toml")
    assert [c.label for c in study.conditions] == ["automated", "cooperative"]
    assert study.scenarios == ("s1_truck_overtake", "s2_sports_car", "s3_ramp_merge")
    first = Counter(design.schedule(study, k)[1].condition.mode for k in range(1, 5))
    assert first == {"automated": 2, "cooperative": 2}
    drives = design.schedule(study, 3)
    assert drives[0].practice and drives[0].number == 0
    assert [d.number for d in drives[1:]] == list(range(1, 7))
    assert {d.seed for d in drives[1:]} == {3}, "per_participant: participant 3 drives variant 3 in both modes"
    ends = [d for d in drives[1:] if "van_der_laan" in d.questionnaires]
    assert [d.number for d in ends] == [3, 6] and all("comfort" in d.questionnaires for d in drives[1:])
    assert ends[0].pause_after_s == 180 and drives[1].pause_after_s == 30


def test_random_order_is_seeded_and_a_permutation(tmp_path: Path) -> None:
    f = write_study(tmp_path, order='"random"', factors='mode = ["automated", "cooperative"]\nlayers = ["on", "off"]')
    study = loader.load(f)
    assert len(study.conditions) == 4 and study.conditions[1].label == "automated-layers_off"
    orders = [design.condition_order(study, k)[1] for k in range(1, 9)]
    assert all(sorted(o) == [0, 1, 2, 3] for o in orders) and len({tuple(o) for o in orders}) > 1
    assert orders == [design.condition_order(loader.load(f), k)[1] for k in range(1, 9)]


def write_study(
    tmp_path: Path, *, order: str = '"williams"', factors: str = 'mode = ["automated", "cooperative"]', extra: str = ""
) -> Path:
    f = tmp_path / "s.toml"
    f.write_text(
        f'name = "s"\norder = {order}\nquestionnaire_dir = "{QDIR}"\n{extra}\n[factors]\n{factors}\n'
        '[drives]\nscenarios = ["s2_sports_car"]\n[questionnaires]\nafter_block = ["van_der_laan"]\n'
    )
    return f


@pytest.mark.parametrize(
    ("factors", "extra", "message"),
    [
        ('mode = ["automatic"]', "", "factors.mode: unknown level 'automatic'; use any of automated, cooperative"),
        ('mode = ["automated"]\nlayer = ["on"]', "", "factors.layer: unknown key; did you mean `layers`?"),
        ('mode = ["automated", "automated"]', "", "factors.mode: a level is named twice"),
        ('mode = ["automated"]', "seed = -1", "seed: -1 is out of range"),
        ('mode = ["automated"]', '[cohort]\nstyles = ["bold"]', "cohort.styles: unknown level 'bold'"),
        ('mode = ["automated"]', "[pauses]\nafter_block_s = -5", "pauses.after_block_s: -5 s is out of range"),
    ],
)
def test_bad_study_files_name_the_field_and_the_fix(tmp_path: Path, factors: str, extra: str, message: str) -> None:
    with pytest.raises(ScenarioError, match="^" + str(tmp_path).replace(".", r"\.") + r"/s\.toml: ") as err:
        loader.load(write_study(tmp_path, factors=factors, extra=extra))
    assert message in str(err.value)


def test_unknown_scenario_questionnaire_and_variants_are_refused(tmp_path: Path) -> None:
    f = write_study(tmp_path)
    text = f.read_text()
    f.write_text(text.replace('"s2_sports_car"', '"s9_nowhere"'))
    with pytest.raises(ScenarioError, match=r"drives\.scenarios: scenario 's9_nowhere' does not load"):
        loader.load(f)
    f.write_text(text.replace('"van_der_laan"', '"van_der_lan"'))
    with pytest.raises(ScenarioError, match=r"questionnaires\.after_block: no questionnaire 'van_der_lan'; use one of"):
        loader.load(f)
    f.write_text(text.replace('scenarios = ["s2_sports_car"]', 'scenarios = ["s2_sports_car"]\nvariants = "some"'))
    with pytest.raises(ScenarioError, match=r'drives\.variants: unknown value .some.; write "nominal", "per_participant" or a list'):
        loader.load(f)
    with pytest.raises(ScenarioError, match="no such study file"):
        loader.load(tmp_path / "absent.toml")


def test_shipped_questionnaires_have_their_sources_items_and_scales() -> None:
    q = {p.stem: questionnaires.load(p) for p in QDIR.glob("*.toml")}
    assert {k: len(v.items) for k, v in q.items()} == {"van_der_laan": 9, "jian_trust": 12, "ueq_s": 8, "felt_in_control": 1, "comfort": 1,
                                                        "nasa_tlx": 6, "ssq": 16, "demographics": 6}  # fmt: skip
    assert {k for k, v in q.items() if v.polarity == "negative"} == {"nasa_tlx", "ssq"}, "higher workload and sickness are worse"
    assert q["van_der_laan"].reverse == {3, 6, 8} and q["jian_trust"].reverse == {1, 2, 3, 4, 5}
    assert (min(q["ueq_s"].values), max(q["ueq_s"].values)) == (-3, 3) and (q["jian_trust"].points, q["van_der_laan"].points) == (7, 5)
    assert all("(19" in v.source or "(20" in v.source or "written for this study" in v.source for v in q.values())


def test_van_der_laan_scores_as_the_source_says() -> None:
    q = questionnaires.load(QDIR / "van_der_laan.toml")
    # the left box everywhere: +2 on the six items whose positive word is left, -2 on the mirrored 3, 6, 8
    assert q.scores({i: 1 for i in range(1, 10)}) == {"usefulness": (2 - 2 + 2 + 2 + 2) / 5, "satisfying": (2 + 2 - 2 - 2) / 4}
    # "useful, pleasant, good, nice, effective, likeable, assisting, desirable, raising alertness": +2 throughout
    best = {1: 1, 2: 1, 3: 5, 4: 1, 5: 1, 6: 5, 7: 1, 8: 5, 9: 1}
    assert q.scores(best) == {"usefulness": 2.0, "satisfying": 2.0}
    assert q.scores({1: 3}) == {"usefulness": None, "satisfying": None}, "an unanswered item: no subscale score"


def test_ssq_scores_as_kennedy_1993_weights_them() -> None:
    ssq = questionnaires.load(QDIR / "ssq.toml")
    # "slight" (1) on every symptom: raw sums N = O = D = 7
    s = ssq.scores({i: 2 for i in range(1, 17)})
    assert s == pytest.approx({"nausea": 7 * 9.54, "oculomotor": 7 * 7.58, "disorientation": 7 * 13.92, "total": 21 * 3.74})
    # only nausea (item 8: in N and D) moderate (2)
    s = ssq.scores({i: 3 if i == 8 else 1 for i in range(1, 17)})
    assert s == pytest.approx({"nausea": 2 * 9.54, "oculomotor": 0.0, "disorientation": 2 * 13.92, "total": 4 * 3.74})


def test_nasa_tlx_has_21_ticks_from_0_to_100() -> None:
    tlx = questionnaires.load(QDIR / "nasa_tlx.toml")
    assert tlx.points == 21 and tlx.values[0] == 0 and tlx.values[-1] == 100 and tlx.sign == -1
    assert tlx.scores({i: 21 for i in range(1, 7)})["raw_tlx"] == 100.0


def test_jian_reverses_the_distrust_items_and_ueq_s_is_centred() -> None:
    jian = questionnaires.load(QDIR / "jian_trust.toml")
    trusting = {i: 1 if i <= 5 else 7 for i in range(1, 13)}
    assert jian.scores(trusting)["trust"] == 7.0 and jian.scores(trusting)["distrust_reversed"] == 7.0
    ueq = questionnaires.load(QDIR / "ueq_s.toml")
    s = ueq.scores({1: 7, 2: 7, 3: 7, 4: 7, 5: 4, 6: 4, 7: 4, 8: 4})
    assert s == {"pragmatic": 3.0, "hedonic": 0.0, "overall": 1.5}
    for q in (jian, ueq):
        for item in q.items:
            assert all(q.position_for(item.number, q.item_score(item.number, p)) == p for p in range(1, q.points + 1))


def test_bad_questionnaire_files_name_the_field(tmp_path: Path) -> None:
    f = tmp_path / "q.toml"
    base = 'name = "q"\ntitle = "t"\nsource = "s"\ninstructions = "i"\npolarity = "positive"\npoints = 3\nanchors = ["a", "b"]\n[subscales]\nall = [1]\n[[items]]\ntext = "x"\n'
    f.write_text(base.replace("points = 3", "points = 3\nvalues = [1, 2]"))
    with pytest.raises(ScenarioError, match=r"values: expected 3 numbers"):
        questionnaires.load(f)
    f.write_text(base.replace("points = 3", "points = 3\nvalues = [1, 2, 3]\nreverse = [2]"))
    with pytest.raises(ScenarioError, match=r"reverse: item 2 does not exist; items are numbered 1..1"):
        questionnaires.load(f)
    f.write_text(base.replace("points = 3", "points = 3\nvalues = [1, 2, 3]").replace('name = "q"', 'name = "other"'))
    with pytest.raises(ScenarioError, match=r"name: 'other' differs from the file's name 'q'"):
        questionnaires.load(f)


def test_the_response_model_is_seeded_and_follows_braking_and_mode() -> None:
    study = loader.load(REPO / "studies" / "paper_pilot.toml")
    calm = [responses.drive_latent(study, k, 1, "automated", 1.0, 0) for k in range(1, 40)]
    hard = [responses.drive_latent(study, k, 1, "automated", 6.0, 0) for k in range(1, 40)]
    coop = [responses.drive_latent(study, k, 1, "cooperative", 1.0, 1) for k in range(1, 40)]
    assert sum(calm) > sum(hard) and sum(coop) > sum(calm)
    assert calm == [responses.drive_latent(study, k, 1, "automated", 1.0, 0) for k in range(1, 40)]
    rows = responses.answers(study, study.questionnaire("jian_trust"), 1, 1, 0.9)
    assert len(rows) == 12 and all(1 <= r["position"] <= 7 for r in rows)
    assert all(r["position"] <= 3 for r in rows[:5]) and all(r["position"] >= 5 for r in rows[5:]), "trusting: distrust items low"


def test_power_table_matches_the_paired_t_test_sample_sizes() -> None:
    def comparison(diffs: list[float]) -> Comparison:
        return Comparison("m", "m", "", "a", "b", (0.0, 0.0), bootstrap_mean(diffs))

    def with_dz(dz: float) -> list[float]:  # 20 differences of mean dz and sample SD 1
        c = math.sqrt(19 / 20)
        return [dz + c * sign for sign in (-1.0, 1.0) * 10]

    rows = power([comparison(with_dz(0.5)), comparison(with_dz(0.8)), comparison([1.0, 1.0, 1.0]), comparison([2.0])])
    assert [round(r.dz, 9) for r in rows[:2]] == [0.5, 0.8] and rows[0].n == 20
    # the paired t-test at 80 % power, alpha 0.05 two-sided, needs 34 and 15 participants (G*Power's exact answers)
    assert [r.n_needed for r in rows[:2]] == [34, 15]
    assert rows[2].n_needed is None, "no spread: no effect size"
    assert rows[3].n_needed is None and rows[3].n == 1


@pytest.mark.parametrize("code", ["Alice", "alice smith", "a.b@lab.org", "P-07", "", "PARTICIPANT7", "1234567"])
def test_names_and_addresses_are_refused_as_participant_codes(code: str) -> None:
    with pytest.raises(ScenarioError, match="participant code"):
        session.check_code(code)


def test_pseudonymous_codes_are_accepted_upper_case() -> None:
    assert [session.check_code(c) for c in ("P07", "p07", "S0123", "42")] == ["P07", "P07", "S0123", "42"]


def test_a_session_reopened_marks_its_running_drive_interrupted_and_numbers_participants(tmp_path: Path) -> None:
    study = loader.load(write_study(tmp_path))
    layout = dataset.StudyLayout(tmp_path / "out")
    first = session.open_session(study, layout, "P01")
    first.begin(1)
    again = session.open_session(study, layout, "p01")
    assert again.number == 1 and again.states[1].status == "interrupted" and again.next_drive() == again.drive(1)
    assert session.open_session(study, layout, "P02").number == 2 and session.open_session(study, layout, "P02").order_group == 1
    again.begin(1)
    with pytest.raises(ScenarioError, match="drive 1 is running: its questionnaires are answered once it is done"):
        again.answer(1, "van_der_laan", {i: 3 for i in range(1, 10)})
    again.end(1, "done")
    again.answer(1, "van_der_laan", {i: 3 for i in range(1, 10)})
    again.answer(1, "van_der_laan", {i: 2 for i in range(1, 10)})  # a re-submit replaces, recorded once
    assert session.open_session(study, layout, "P01").states[1].answered == ["van_der_laan"]
    with pytest.raises(ScenarioError, match="item 9 unanswered"):
        again.answer(1, "van_der_laan", {i: 3 for i in range(1, 9)})
    with pytest.raises(ScenarioError, match=r"van_der_laan: no item 10; its items are 1\.\.9"):
        again.answer(1, "van_der_laan", {i: 3 for i in range(1, 11)})
    with pytest.raises(ScenarioError, match=f"questionnaire 'nasa_tlx': study {study.name!r} uses "):
        again.answer(1, "nasa_tlx", {1: 3})


def test_drive_overrides_reach_every_drive_but_the_practice_and_make_their_own_runs(tmp_path: Path) -> None:
    from coop_sim.study import simulate

    f = write_study(tmp_path)
    f.write_text(f.read_text().replace('scenarios = ["s2_sports_car"]', 'scenarios = ["s2_sports_car"]\nset = ["duration_s=12"]'))
    f.write_text(f.read_text() + '[practice]\nscenario = "s2_sports_car"\n')
    study = loader.load(f)
    drives = design.schedule(study, 1)
    assert [d.overrides for d in drives] == [(), ("duration_s=12",), ("duration_s=12",)]
    people = simulate.cohort(study, 1)
    _, runs = simulate.plan(study, people)
    early = ("driver.style=early", "driver.participant=1")  # the first virtual participant's style (the default cohort's first)
    assert [(r.name.split("~")[0], r.mode, r.overrides) for r in runs] == [
        ("s2_sports_car", "cooperative", early),
        ("s2_sports_car", "automated", ("duration_s=12",)),
        ("s2_sports_car", "cooperative", ("duration_s=12", *early)),
    ]
    assert runs[0].name == "s2_sports_car~early-p1" and runs[1].name.startswith("s2_sports_car~set")
    assert runs[2].name.startswith("s2_sports_car~early-p1~set")
    f.write_text(f.read_text().replace('set = ["duration_s=12"]', 'set = ["nowhere.at_all=1"]'))
    with pytest.raises(ScenarioError, match=r"drives\.set: s2_sports_car does not load with these overrides"):
        loader.load(f)


def test_the_virtual_cohort_draws_mixed_styles_each_with_its_own_draws(tmp_path: Path) -> None:
    from coop_sim.human.participant import STYLES as DRIVER_STYLES
    from coop_sim.study import simulate

    study = loader.load(write_study(tmp_path))  # no [cohort]: every participant style, cycled
    people = simulate.cohort(study, 7)
    assert [p.style for p in people] == [*DRIVER_STYLES, *DRIVER_STYLES[:2]]
    assert simulate.style_overrides("late", 2) == ("driver.style=late", "driver.participant=2")
    assert simulate.style_overrides("late", 7) != simulate.style_overrides("late", 2), "another participant of the style draws anew"
    assert simulate.style_overrides("plain", 3) == ()
    schedules, runs = simulate.plan(study, people)
    automated = {r.key for r in runs if r.mode == "automated"}
    assert len(automated) == len({(d.scenario, d.seed) for ds in schedules.values() for d in ds if d.condition.mode == "automated"})
    assert {r.name.split("~")[1] for r in runs if r.mode == "cooperative"} == {f"{p.style}-p{p.number}" for p in people}
    with pytest.raises(ScenarioError, match="style 'bold': unknown; use one of plain, early"):
        simulate.style_overrides("bold", 1)
