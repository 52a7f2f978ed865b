"""axe-core (services/hmi's pinned dev dependency) over every page a person reads, in Chromium: the
HMI's GUI page and the driver view (a replay), the study console and the participant's page (the
console's real process, a session open), a batch report and a study report. Each page, once it has
drawn, has 0 violations of axe's default rules (WCAG 2 A and AA, and its best practices)."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from pathlib import Path

import pytest

from coop_sim.apps import headless
from coop_sim.evaluation.report import write_report
from coop_sim.results.run_files import BatchLayout, RunKey
from tests.helpers import start_hmi
from tests.system import test_study_console, test_study_participant_page
from tests.system.test_study_console import post

REPO = Path(__file__).resolve().parents[2]
AXE = REPO / "services" / "hmi" / "node_modules" / "axe-core" / "axe.min.js"
CLI = [sys.executable, "-m", "coop_sim.apps.cli"]


def violations(page) -> list[str]:
    """axe's violations on ``page``, one line each: the rule, its impact, the elements."""
    page.add_script_tag(path=str(AXE))
    result = page.evaluate("axe.run(document).then(r => ({passes: r.passes.length, violations: r.violations.map(v => "
                           "({id: v.id, impact: v.impact, targets: v.nodes.map(n => n.target.join(' '))}))}))")  # fmt: skip
    assert result["passes"] > 10, f"axe checked next to nothing: {result}"
    return [f"{v['id']} ({v['impact']}): {', '.join(v['targets'])}" for v in result["violations"]]


def replay(stack: ExitStack, tmp_path: Path, nominal_runs) -> str:
    _, run = nominal_runs.get("s2_sports_car", "cooperative")
    hmi, url = start_hmi("--replay", str(run), log=tmp_path / "hmi.log")
    stack.enter_context(hmi)
    return url


def gui(page, stack: ExitStack, tmp_path: Path, nominal_runs) -> None:
    page.goto(replay(stack, tmp_path, nominal_runs))
    page.wait_for_function("window.hmi && window.hmi.state.ready && window.hmi.state.scenesDrawn > 0", timeout=30_000)


def driver(page, stack: ExitStack, tmp_path: Path, nominal_runs) -> None:
    page.goto(replay(stack, tmp_path, nominal_runs) + "driver")
    page.wait_for_function("window.driver && window.driver.state.ready && window.driver.state.framesRendered > 0", timeout=30_000)


def console(study: Path, stack: ExitStack, tmp_path: Path) -> str:
    """The study console's process on ``study`` with participant P01's session open: its address."""
    port = headless.free_port()
    proc = test_study_console.start_console(study, tmp_path / "out", port)
    stack.callback(proc.wait, timeout=30)
    stack.callback(proc.terminate)
    return f"http://127.0.0.1:{port}"


def study_console(page, stack: ExitStack, tmp_path: Path, nominal_runs) -> None:
    page.goto(console(test_study_console.study_file(tmp_path), stack, tmp_path) + "/")
    page.fill("#code", "p01")
    page.click("#open")
    page.wait_for_selector("#session:not([hidden])", timeout=10_000)


def participant(page, stack: ExitStack, tmp_path: Path, nominal_runs) -> None:
    base = console(test_study_participant_page.study_file(tmp_path), stack, tmp_path)
    page.goto(base + "/")
    assert post(page, "/api/open", {"code": "P01"})[0] == 200
    page.goto(base + "/participant")
    page.wait_for_selector("#agree", timeout=10_000)


def batch_report(page, stack: ExitStack, tmp_path: Path, nominal_runs) -> None:
    layout = BatchLayout(tmp_path / "batch")
    for mode in ("automated", "cooperative"):
        layout.write(nominal_runs.get("s2_sports_car", mode)[0], RunKey("s2_sports_car", mode, 0))
    layout.finish({})
    page.goto(write_report(tmp_path / "batch").as_uri())


def study_report(page, stack: ExitStack, tmp_path: Path, nominal_runs) -> None:
    study = tmp_path / "tiny.toml"
    study.write_text(
        f'name = "tiny"\ntitle = "a tiny study"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\nseed = 5\n'
        '[factors]\nmode = ["automated", "cooperative"]\n'
        '[drives]\nscenarios = ["s2_sports_car"]\nvariants = [0]\nset = ["duration_s=4"]\n'
        '[questionnaires]\nafter_drive = ["comfort"]\n'
    )
    out = tmp_path / "out"
    for cmd in (["study", "simulate", str(study), "--participants", "2", "--out", str(out)], ["study", "report", str(out)]):
        done = subprocess.run([*CLI, *cmd], capture_output=True, text=True, cwd=REPO, timeout=600)
        assert done.returncode == 0, done.stdout + done.stderr
    page.goto((out / "report" / "index.html").as_uri())


Opener = Callable[..., None]


@pytest.fixture
def page(browser) -> Iterator:
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    yield ctx.new_page()
    ctx.close()


#: Pages whose fix is another engineer's: strict, so the case fails once the page is fixed and the mark must go.
KNOWN: dict[Opener, str] = {}  # a page with violations known, and why (none now)


@pytest.mark.parametrize(
    "open_page",
    [
        pytest.param(f, id=f.__name__, marks=[pytest.mark.xfail(raises=AssertionError, strict=True, reason=KNOWN[f])] if f in KNOWN else [])
        for f in (gui, driver, study_console, participant, batch_report, study_report)
    ],
)
def test_axe_finds_no_violation(open_page: Opener, page, tmp_path: Path, nominal_runs) -> None:
    with ExitStack() as stack:
        open_page(page, stack, tmp_path, nominal_runs)
        found = violations(page)
        assert not found, "axe's violations:\n" + "\n".join(found)
