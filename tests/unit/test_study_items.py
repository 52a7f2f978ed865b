"""Questionnaire items beyond rating scales: free text, a number with its range, a single choice, a
0-100 slider and scales of up to 21 points; each answer checked as its type says, errors in the
files naming the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from coop_sim.contracts.errors import ScenarioError
from coop_sim.study import questionnaires

REPO = Path(__file__).resolve().parents[2]
QDIR = REPO / "studies" / "questionnaires"

HEAD = 'name = "q"\ntitle = "Q"\nsource = "here"\ninstructions = "answer"\n'


def write(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "q.toml"
    f.write_text(HEAD + text)
    return f


def test_demographics_store_every_type_and_score_only_the_slider() -> None:
    q = questionnaires.load(QDIR / "demographics.toml")
    assert [i.kind for i in q.items] == ["number", "choice", "number", "choice", "slider", "text"]
    assert q.scales == ("general_trust",)
    age = q.check(1, 34)
    assert (age.kind, age.value, age.score) == ("number", 34.0, None)
    gender = q.check(2, 4)
    assert (gender.position, gender.text, gender.score) == (4, "prefer not to say", None)
    vas = q.check(5, 72.5)
    assert (vas.value, vas.score) == (72.5, 72.5)
    assert q.check(6, "").text == "" and q.check(6, "glasses").text == "glasses"
    assert q.scores({5: 72.5}) == {"general_trust": 72.5}


@pytest.mark.parametrize(
    ("item", "raw", "words"),
    [
        (1, 17, "item 1 (number): 17 is not in 18..99"),
        (1, 34.5, "item 1 (number): expected a whole number, got 34.5"),
        (1, "34", "item 1 (number): expected a number"),
        (1, True, "expected a number"),
        (2, 5, "item 2 (choice): option 5 is not in 1..4"),
        (2, 0, "option 0 is not in 1..4"),
        (2, "man", "item 2 (choice): expected a number"),
        (5, 100.5, "item 5 (slider): 100.5 is not in 0..100"),
        (5, -1, "is not in 0..100"),
        (5, float("nan"), "expected a number"),
        (6, 7, "item 6 (text): expected a text"),
        (6, "x" * 501, "item 6 (text): 501 characters, at most 500"),
        (7, 1, "demographics: no item 7; its items are 1..6"),
    ],
)
def test_answers_out_of_type_or_range_are_refused_with_the_reason(item: int, raw: object, words: str) -> None:
    q = questionnaires.load(QDIR / "demographics.toml")
    with pytest.raises(ValueError) as err:
        q.check(item, raw)
    assert words in str(err.value)


def test_a_21_point_scale_takes_every_position_and_a_reversed_slider_scores_from_the_other_end(tmp_path: Path) -> None:
    tlx = questionnaires.load(QDIR / "nasa_tlx.toml")
    assert [tlx.check(1, p).score for p in (1, 11, 21)] == [0.0, 50.0, 100.0]
    with pytest.raises(ValueError, match=r"position 22 is not in 1\.\.21"):
        tlx.check(1, 22)
    q = questionnaires.load(
        write(
            tmp_path,
            'polarity = "negative"\nreverse = [2]\n[subscales]\nvas = [1, 2]\n'
            '[[items]]\ntype = "slider"\ntext = "a"\nleft = "no"\nright = "yes"\n'
            '[[items]]\ntype = "slider"\ntext = "b"\nleft = "yes"\nright = "no"\n',
        )
    )
    assert q.points == 0 and q.check(2, 30).score == 70.0 and q.scores({1: 20, 2: 30}) == {"vas": 45.0}


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('[[items]]\ntype = "choice"\ntext = "a"\noptions = ["only"]\n', "items[0].options: 1 options"),
        ('[[items]]\ntype = "choice"\ntext = "a"\noptions = ["x", "x"]\n', "items[0].options: an option is named twice"),
        ('[[items]]\ntype = "number"\ntext = "a"\nmin = 5\nmax = 5\n', "items[0].max: 5 is not above min 5"),
        ('[[items]]\ntype = "number"\ntext = "a"\nmax = 5\n', "items[0].min: missing"),
        ('[[items]]\ntype = "text"\ntext = "a"\nmax_chars = 5000\n', "items[0].max_chars: 5000 is out of range"),
        ('[[items]]\ntype = "texts"\ntext = "a"\n', "items[0].type: "),
        ('[[items]]\ntype = "text"\ntext = "a"\nleft = "x"\nright = "y"\n', "items[0].left: a text item has no anchors"),
        (
            'polarity = "positive"\n[subscales]\nall = [1]\n[[items]]\ntype = "text"\ntext = "a"\n',
            "subscales.all: item 1 is a text item, which has no score",
        ),
        ('reverse = [1]\n[[items]]\ntype = "choice"\ntext = "a"\noptions = ["x", "y"]\n', "reverse: item 1 is a choice item"),
        ('points = 22\nvalues = []\n[[items]]\ntext = "a"\n', "points: 22 is out of range"),
    ],
)
def test_bad_item_definitions_name_the_field(tmp_path: Path, text: str, words: str) -> None:
    with pytest.raises(ScenarioError) as err:
        questionnaires.load(write(tmp_path, text))
    assert words in str(err.value) and str(tmp_path / "q.toml") in str(err.value)
