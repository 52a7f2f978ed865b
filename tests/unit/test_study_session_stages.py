"""The session around the drives, as the study file's ``[session]`` declares it: consent first
(declining ends the session cleanly, with no drive), the questionnaires before the first drive and
after the last, a stop rule on the SSQ and the experimenter's stop, withdrawal and exclusion, each
recorded with its reason and the data kept, marked, and analysed or not as the study file says."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from coop_sim.contracts.errors import CoopSimError, ScenarioError
from coop_sim.study import dataset, live, loader
from coop_sim.study.console import Console

REPO = Path(__file__).resolve().parents[2]
QDIR = REPO / "studies" / "questionnaires"
SSQ_NONE = {n: 1 for n in range(1, 17)}  # every symptom "none": total 0
SSQ_SEVERE = {n: 4 for n in range(1, 17)}  # every symptom "severe": total 3.74 * (21 + 21 + 21) = 235.62
DEMOGRAPHICS = {1: 30, 2: 1, 3: 10, 4: 2, 5: 60.0, 6: ""}


def study_file(folder: Path, session: str = "", extra: str = "") -> Path:
    (folder / "consent.txt").write_text("You may stop at any time.\n")
    f = folder / "stages.toml"
    f.write_text(
        f'name = "stages"\nquestionnaire_dir = "{QDIR}"\n[factors]\nmode = ["automated", "cooperative"]\n'
        '[drives]\nscenarios = ["s2_sports_car"]\n[questionnaires]\nafter_drive = ["comfort"]\n'
        + (
            session
            or '[session]\nconsent = "consent.txt"\nbefore = ["demographics", "ssq"]\nafter = ["ssq"]\n'
            '[[session.stop_rules]]\nquestionnaire = "ssq"\nscore = "total"\nabove = 100\n'
        )
        + extra
    )
    return f


def console(tmp_path: Path, **kw: str) -> Console:
    return Console(loader.load(study_file(tmp_path, **kw)), tmp_path / "out", live.RunnerConfig())


def participant_row(tmp_path: Path, code: str) -> dict:
    return pq.ParquetFile(tmp_path / "out" / "participants" / f"participant={code}" / "participants.parquet").read().to_pylist()[0]


def test_a_whole_session_in_order_and_the_ssq_before_and_after(tmp_path: Path) -> None:
    c = console(tmp_path)
    s = c.open("P01")
    assert c.participant_view() == {"kind": "consent", "participant": "P01", "text": "You may stop at any time."}
    with pytest.raises(ScenarioError, match="P01 has not answered the consent yet"):
        s.begin(1)
    with pytest.raises(ScenarioError, match="has not answered the consent yet"):
        s.answer_stage("before", "demographics", DEMOGRAPHICS)
    s.give_consent(True)
    view = c.participant_view()
    assert (view["kind"], view["stage"], view["name"], view["drive"]) == ("questionnaire", "before", "demographics", None)
    assert [i["kind"] for i in view["items"]][:2] == ["number", "choice"] and view["items"][0]["min"] == 18
    with pytest.raises(ScenarioError, match="has not answered 'demographics' yet, which comes before the first drive"):
        s.begin(1)
    s.answer_stage("before", "demographics", DEMOGRAPHICS)
    assert c.participant_view()["name"] == "ssq"
    with pytest.raises(ScenarioError, match="the after stage has no questionnaire 'demographics'"):
        s.answer_stage("after", "demographics", DEMOGRAPHICS)
    with pytest.raises(ScenarioError, match="drive 1 is not done: the questionnaires after the last drive come after it"):
        s.answer_stage("after", "ssq", SSQ_NONE)
    s.answer_stage("before", "ssq", SSQ_NONE)
    for n in (1, 2):
        s.begin(n)
        s.end(n, "done")
        s.answer(n, "comfort", {1: 5})
    with pytest.raises(ScenarioError, match="the drives have begun"):
        s.answer_stage("before", "ssq", SSQ_NONE)
    view = c.participant_view()
    assert (view["stage"], view["name"]) == ("after", "ssq") and s.outcome is None
    s.answer_stage("after", "ssq", {**SSQ_NONE, 1: 2, 2: 3})  # general discomfort slight, fatigue moderate
    assert s.outcome is not None and s.outcome["status"] == "complete"
    assert c.participant_view()["kind"] == "end"
    rows = dataset.rows(dataset.read(dataset.StudyLayout(tmp_path / "out"), "stage_responses"))
    got = {(r["stage"], r["questionnaire"], r["item"]): (r["kind"], r["position"], r["value"], r["text"]) for r in rows}
    assert got[("before", "demographics", 1)] == ("number", None, 30.0, None)
    assert got[("before", "demographics", 2)] == ("choice", 1, None, "woman")
    assert got[("after", "ssq", 2)] == ("scale", 3, None, None)
    row = participant_row(tmp_path, "P01")
    assert (row["consent"], row["status"], row["analysed"]) == ("agreed", "complete", True)


def test_declining_consent_ends_the_session_without_a_drive(tmp_path: Path) -> None:
    c = console(tmp_path)
    s = c.open("P02")
    s.give_consent(False)
    assert c.participant_view()["kind"] == "end" and s.outcome is not None and s.outcome["status"] == "declined"
    with pytest.raises(ScenarioError, match=r"session has ended \(declined: the participant did not agree"):
        s.begin(1)
    with pytest.raises(ScenarioError, match="has answered the consent already"):
        s.give_consent(True)
    c.close()  # nothing is due from a session that ended
    row = participant_row(tmp_path, "P02")
    assert (row["consent"], row["status"], row["analysed"]) == ("declined", "declined", False)
    assert not (tmp_path / "out" / "drives" / "participant=P02" / "drives.parquet").exists() or all(
        r["status"] == "planned" for r in dataset.rows(dataset.read(dataset.StudyLayout(tmp_path / "out"), "drives"))
    )


def test_the_ssq_stop_rule_ends_the_session_and_says_why(tmp_path: Path) -> None:
    c = console(tmp_path)
    s = c.open("P03")
    s.give_consent(True)
    s.answer_stage("before", "demographics", DEMOGRAPHICS)
    s.answer_stage("before", "ssq", SSQ_SEVERE)
    assert s.outcome is not None and (s.outcome["status"], s.outcome["by"]) == ("stopped", "rule")
    assert s.outcome["reason"] == "stop rule: ssq total 235.62 above 100"
    assert any("session stopped by the rule" in n["text"] for n in s.notes)
    with pytest.raises(ScenarioError, match="session has ended"):
        s.begin(1)
    saved = json.loads((tmp_path / "out" / "sessions" / "P03.json").read_text())
    assert saved["outcome"]["status"] == "stopped" and saved["consent"]["answer"] == "agreed"
    assert (participant_row(tmp_path, "P03")["status"], participant_row(tmp_path, "P03")["analysed"]) == ("stopped", True)


@pytest.mark.parametrize(("outcome", "analysed"), [("withdrawn", False), ("excluded", False), ("stopped", True)])
def test_the_experimenter_ends_a_session_with_a_reason_and_the_data_are_marked(tmp_path: Path, outcome: str, analysed: bool) -> None:
    c = console(tmp_path)
    s = c.open("P04")
    s.give_consent(True)
    with pytest.raises(ScenarioError, match=f"{outcome}: give the reason"):
        c.finish(outcome, "  ")
    with pytest.raises(ScenarioError, match="ended early as stopped, withdrawn or excluded"):
        c.finish("complete", "why not")
    c.finish(outcome, "felt dizzy")
    assert s.outcome == {**s.outcome, "status": outcome, "reason": "felt dizzy", "by": "experimenter"}
    assert c.state()["outcome"]["status"] == outcome and c.state()["analysed"] is analysed
    row = participant_row(tmp_path, "P04")
    assert (row["status"], row["status_reason"], row["analysed"]) == (outcome, "felt dizzy", analysed)
    reopened = Console(loader.load(tmp_path / "stages.toml"), tmp_path / "out", live.RunnerConfig()).open("P04")
    assert reopened.outcome is not None and reopened.outcome["status"] == outcome, "the ending survives a restart"


def test_a_study_that_keeps_withdrawn_data_analyses_them(tmp_path: Path) -> None:
    c = console(tmp_path, session='[session]\nwithdrawn = "analyse"\n')
    s = c.open("P05")
    s.finish("withdrawn", "asked to stop")
    assert s.analysed and participant_row(tmp_path, "P05")["analysed"] is True


def test_answers_after_the_end_are_refused(tmp_path: Path) -> None:
    c = console(tmp_path, session='[session]\nafter = ["ssq"]\n')
    s = c.open("P06")
    s.begin(1)
    s.end(1, "done")
    c.finish("withdrawn", "asked to stop")
    with pytest.raises(ScenarioError, match="session has ended"):
        s.answer(1, "comfort", {1: 3})
    with pytest.raises(CoopSimError, match="ended already"):
        c.finish("stopped", "again")


@pytest.mark.parametrize(
    ("session", "words"),
    [
        ('[session]\nconsent = "absent.txt"\n', "session.consent: cannot read"),
        ('[session]\nbefore = ["ssqq"]\n', "session.before: no questionnaire 'ssqq'"),
        ('[session]\nwithdrawn = "delete"\n', "session.withdrawn: "),
        ('[session]\n[[session.stop_rules]]\nquestionnaire = "ssq"\nscore = "total"\nabove = 100\n',
         "session.stop_rules[0].questionnaire: 'ssq' is never asked in this study"),
        ('[session]\nbefore = ["ssq"]\n[[session.stop_rules]]\nquestionnaire = "ssq"\nscore = "sum"\nabove = 100\n',
         "session.stop_rules[0].score: ssq has no score 'sum'; use one of disorientation, nausea, oculomotor, total"),
        ('[session]\nbefore = ["ssq"]\n[[session.stop_rules]]\nquestionnaire = "ssq"\nscore = "total"\n',
         "session.stop_rules[0].above: missing"),
        ('[session]\nbefor = ["ssq"]\n', "session.befor: unknown key"),
    ],
)  # fmt: skip
def test_bad_session_stages_name_the_field(tmp_path: Path, session: str, words: str) -> None:
    (tmp_path / "empty.txt").write_text("")
    with pytest.raises(ScenarioError) as err:
        loader.load(study_file(tmp_path, session=session))
    assert str(err.value).startswith(str(tmp_path / "stages.toml")) and words in str(err.value), str(err.value)


def test_an_empty_consent_text_is_refused(tmp_path: Path) -> None:
    (tmp_path / "empty.txt").write_text("\n")
    with pytest.raises(ScenarioError, match=r"session\.consent: .*empty\.txt is empty; write the consent text"):
        loader.load(study_file(tmp_path, session='[session]\nconsent = "empty.txt"\n'))


def test_the_shipped_2x2_study_declares_every_stage_and_its_hypotheses() -> None:
    s = loader.load("mode_layers")
    assert s.session.consent.startswith("Consent to take part") and s.session.before == ("demographics", "ssq")
    assert s.session.after == ("ssq",) and s.session.stop_rules[0].above == 100
    assert [(h.name, h.direction) for h in s.hypotheses] == [("H1", "greater"), ("H2", "less"), ("H3", "less"), ("H4", "two-sided")]
    assert s.hypotheses[3].contrast.startswith("interaction mode x layers")


def test_study_check_prints_the_stages_and_the_hypotheses(capsys) -> None:
    import argparse

    from coop_sim.study.commands import cmd_check

    assert cmd_check(argparse.Namespace(study="mode_layers", participants=1)) == 0
    out = capsys.readouterr().out
    assert "session: consent (" in out and "-> before the first drive: demographics, ssq -> the drives" in out
    assert "-> after the last drive: ssq" in out and "stop rule: the session stops when ssq total is above 100" in out
    assert "data of a withdrawn participant: exclude; of a stopped session: analyse" in out
    assert "hypothesis H3: nasa_tlx.raw_tlx, main effect of mode" in out


def test_a_session_stopped_for_sickness_still_takes_the_ssq_after_and_nothing_else(tmp_path: Path) -> None:
    c = console(tmp_path)
    s = c.open("P07")
    s.give_consent(True)
    s.answer_stage("before", "demographics", DEMOGRAPHICS)
    s.answer_stage("before", "ssq", SSQ_NONE)
    s.begin(1)
    s.end(1, "done")
    s.answer(1, "comfort", {1: 2})
    c.finish("stopped", "nausea during drive 1")
    view = c.participant_view()
    assert (view["kind"], view["stage"], view["name"]) == ("questionnaire", "after", "ssq"), "the SSQ at the stop"
    with pytest.raises(ScenarioError, match="session has ended"):
        s.begin(2)
    s.answer_stage("after", "ssq", SSQ_SEVERE)  # over the rule's threshold: the session is stopped already
    assert s.outcome is not None and (s.outcome["status"], s.outcome["by"]) == ("stopped", "experimenter")
    assert c.participant_view()["kind"] == "end"
    layout = dataset.StudyLayout(tmp_path / "out")
    stages = {r["stage"] for r in dataset.rows(dataset.read(layout, "stage_responses")) if r["questionnaire"] == "ssq"}
    assert stages == {"before", "after"}
