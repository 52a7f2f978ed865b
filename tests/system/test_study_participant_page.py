"""The participant's page in Chromium against the console's real process: the consent first, then
the questionnaires before the first drive with every item type (a number with its range, a single
choice, a 0-100 slider, free text) and a 21-point scale answered by keyboard (digits typed in a
row, Home, End) and pointer; the server refuses an answer out of range and the page says why; the
experimenter withdraws the participant with a reason, and the next participant declines consent.
No drive runs: the stages before the first drive need none."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
from pathlib import Path

import pyarrow.dataset as ds

from tests.system.test_study_console import post

REPO = Path(__file__).resolve().parents[2]


def study_file(folder: Path) -> Path:
    (folder / "consent.txt").write_text("Taking part is voluntary.\nYou may stop at any time.\n")
    f = folder / "page.toml"
    f.write_text(
        f'name = "page"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\n'
        '[factors]\nmode = ["automated", "cooperative"]\n[drives]\nscenarios = ["s2_sports_car"]\nset = ["duration_s=2"]\n'
        '[questionnaires]\nafter_drive = ["comfort"]\n'
        '[session]\nconsent = "consent.txt"\nbefore = ["demographics", "nasa_tlx"]\n'
    )
    return f


def rows(out: Path, table: str, participant: str) -> list[dict]:
    return [r for r in ds.dataset(out / table, partitioning="hive").to_table().to_pylist() if r["participant"] == participant]


def test_consent_every_item_type_and_a_21_point_scale_by_keyboard(browser, tmp_path: Path) -> None:
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "coop_sim.apps.cli", "study", "console", str(study_file(tmp_path)), "--out", str(out), "--port", "0",
           "--runner", "headless"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout is not None
        found = re.search(r"(http://127\.0\.0\.1:\d+)/ \(experimenter\)", proc.stdout.readline())
        assert found
        base = found[1]
        console, page = browser.new_page(), browser.new_page()
        console.goto(base + "/")
        assert post(console, "/api/open", {"code": "P01"})[0] == 200
        page.goto(base + "/participant")
        page.wait_for_selector("#agree", timeout=10_000)
        assert "You may stop at any time." in page.inner_text("#consent-text")
        status, error = post(console, "/api/start", {})
        assert status == 400 and "P01 has not answered the consent yet" in error, error
        page.click("#agree")
        # demographics: a number, a choice, a number, a choice, a slider, free text
        page.wait_for_selector("#item-6 textarea", timeout=10_000)
        page.keyboard.type("17")  # the first field has the focus; out of range, which the server refuses
        page.keyboard.press("Enter")
        page.keyboard.press("2")  # the choice's second option
        page.keyboard.press("Enter")
        page.keyboard.type("12")
        page.keyboard.press("Enter")
        page.click("#item-4 input[value='5']")  # the pointer
        page.keyboard.press("Enter")
        assert page.inner_text("#item-5 .readout") == "not answered", "a slider is unanswered until it is moved"
        page.keyboard.press("Home")
        for _ in range(7):
            page.keyboard.press("PageUp")
        page.keyboard.press("ArrowLeft")
        assert page.inner_text("#item-5 .readout") == "69.0"
        page.keyboard.press("Enter")
        page.keyboard.type("glasses")
        page.click("#submit")
        page.wait_for_function("document.getElementById('error').textContent.includes('17 is not in 18..99')", timeout=10_000)
        page.fill("#item-1 input", "34")
        page.click("#submit")
        # the raw NASA-TLX: six 21-tick lines
        page.wait_for_function("document.body.innerText.includes('Workload (raw NASA-TLX)')", timeout=10_000)
        for keys in (["1", "5"], ["2", "1"], ["End"], ["Home"], ["9"], ["ArrowRight"]):
            for k in keys:
                page.keyboard.press(k)
            page.keyboard.press("Enter")  # the next line; after the last, the answers are sent
        page.wait_for_function("!document.getElementById('item-1')", timeout=10_000)
        answers = {(r["questionnaire"], r["item"]): r for r in rows(out, "stage_responses", "P01")}
        assert [answers["nasa_tlx", i]["position"] for i in range(1, 7)] == [15, 21, 21, 1, 9, 11]
        assert answers["nasa_tlx", 1]["score"] == 70.0
        assert (answers["demographics", 1]["value"], answers["demographics", 3]["value"]) == (34.0, 12.0)
        assert (answers["demographics", 2]["text"], answers["demographics", 4]["text"]) == ("man", "daily")
        assert (answers["demographics", 5]["value"], answers["demographics", 6]["text"]) == (69.0, "glasses")
        # the experimenter: the participant withdraws
        console.fill("#reason", "asked to stop before the first drive")
        console.click("#withdraw")
        console.wait_for_function("document.getElementById('outcome').textContent.includes('withdrawn')", timeout=10_000)
        assert "left out of the analysis" in console.inner_text("#outcome")
        page.wait_for_function("document.body.innerText.includes('The session has ended')", timeout=10_000)
        (p1,) = rows(out, "participants", "P01")
        assert (p1["status"], p1["status_reason"], p1["analysed"]) == ("withdrawn", "asked to stop before the first drive", False)
        # the next participant declines
        assert post(console, "/api/close", {})[0] == 200
        assert post(console, "/api/open", {"code": "P02"})[0] == 200
        page.wait_for_selector("#decline", timeout=10_000)
        page.click("#decline")
        page.wait_for_function("document.body.innerText.includes('The session has ended')", timeout=10_000)
        (p2,) = rows(out, "participants", "P02")
        assert (p2["consent"], p2["status"], p2["analysed"]) == ("declined", "declined", False)
        assert {r["status"] for r in rows(out, "drives", "P01") + rows(out, "drives", "P02")} == {"planned"}, "no drive ran"
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
