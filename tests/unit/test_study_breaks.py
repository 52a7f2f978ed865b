"""A study's ``[pauses]`` are breaks a live session keeps: the next drive cannot start before the
break is over (or the experimenter ends it early, which is recorded), and the participant's page
shows the break with its time left."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coop_sim.contracts.errors import ScenarioError
from coop_sim.study import live, loader
from coop_sim.study.console import Console

REPO = Path(__file__).resolve().parents[2]


def study_file(folder: Path) -> Path:
    f = folder / "breaks.toml"
    f.write_text(
        f'name = "breaks"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n'
        '[factors]\nmode = ["automated", "cooperative"]\n[drives]\nscenarios = ["s2_sports_car"]\n'
        '[questionnaires]\nafter_drive = ["comfort"]\n[pauses]\nafter_drive_s = 30\nafter_block_s = 600\n'
    )
    return f


def test_the_next_drive_waits_for_the_break_after_the_answers(tmp_path: Path) -> None:
    console = Console(loader.load(study_file(tmp_path)), tmp_path / "out", live.RunnerConfig())
    s = console.open("P01")
    s.begin(1)
    s.end(1, "done")
    assert s.current_break() is None, "the questionnaire comes first; the break starts after it"
    assert console.participant_view()["kind"] == "questionnaire"
    s.answer(1, "comfort", {1: 5})
    b = s.current_break()
    assert b is not None and b["after_drive"] == 1 and b["planned_s"] == 600 and 590 < b["remaining_s"] <= 600
    view = console.participant_view()
    assert view["kind"] == "break" and 590 < view["remaining_s"] <= 600
    assert console.state()["break"]["after_drive"] == 1
    with pytest.raises(ScenarioError, match=r"on a break after drive 1 \(\d+ of 600 s left\)"):
        console.start(None)
    assert s.states[2].status == "planned"
    # the break is kept on disk: a console restarted mid-break still enforces it
    again = Console(loader.load(study_file(tmp_path)), tmp_path / "out", live.RunnerConfig()).open("P01")
    assert again.current_break() is not None
    # its time up, it ends by itself and is recorded as elapsed
    assert again.current_break(now=b["start_unix_s"] + 600.5) is None
    saved = json.loads(again.path.read_text())["breaks"]
    assert saved == [
        {**{k: b[k] for k in ("after_drive", "start_unix_s", "planned_s")}, "end_unix_s": b["start_unix_s"] + 600, "ended": "elapsed"}
    ]


def test_the_experimenter_may_end_a_break_early_and_it_is_noted(tmp_path: Path) -> None:
    console = Console(loader.load(study_file(tmp_path)), tmp_path / "out", live.RunnerConfig())
    s = console.open("P02")
    s.begin(1)
    s.end(1, "done")
    s.answer(1, "comfort", {1: 4})
    ended = s.end_break()
    assert ended["ended"] == "early" and s.current_break() is None
    assert "break after drive 1 ended early by the experimenter" in s.notes[-1]["text"]
    with pytest.raises(ScenarioError, match="no break is on"):
        s.end_break()
    s.begin(2)  # now allowed
    s.end(2, "done")
    s.answer(2, "comfort", {1: 4})
    assert s.current_break() is None, "no break after the last drive"
