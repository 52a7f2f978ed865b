"""A 2 x 2 study (mode x the GUI's layers, written here as a lab would) live through the driver
station's real processes: the study console (live runner: each drive a ``coop-sim serve``), the
HMI with the pointer as gaze, and in Chromium the console's page, the participant's page, the
driver view and the GUI (``services/hmi/index.html``). P01 agrees to the consent, answers the SSQ
before the first drive, drives the four conditions in their Williams order, and answers the SSQ
after the last. After each drive (a block here) the break (ten minutes, longer than the test)
holds the next drive: the console refuses to start it and the participant's page shows the break,
until the experimenter ends it on the console, which the session records. In each layers-off drive
the GUI draws the scenes with no plan, no prediction arrow and no selection (read from the page
after every frame it drew); in a layers-on drive of the same scenario and variant it draws the plan
and the sports car's prediction arrow. P02 agrees, answers the SSQ, drives once and withdraws; the
report leaves P02 out and says so. LabRecorder's own recorder (the ``labrecorder`` package's Python
bindings) records the drives' LSL streams for the whole session into one XDF file, each drive
waiting for it (``--lsl-wait``), and ``docs/STUDY.md``'s recipe (``coop_sim.study.xdf``) finds
every drive of the dataset in it by participant, drive and attempt."""

from __future__ import annotations

import gc
import json
from dataclasses import dataclass
from pathlib import Path

import pyarrow.dataset as ds
import pytest

from coop_sim.apps import headless
from tests.helpers import Process, start_hmi, with_token
from tests.system.test_driver import open_driver
from tests.system.test_study_console import post
from tests.system.test_study_live import ROW, VIEWPORT, Station

REPO = Path(__file__).resolve().parents[2]
SSQ_ITEMS = 16
#: After every drive the GUI page records each scene it drew: the drive's layers, whether it drew a
#: plan, and how many vehicles it drew predicted, selected or with a prediction arrow.
RECORD_JS = """() => {
  window.drawn = [];
  let last = null;
  const frame = () => {
    const s = window.hmi && window.hmi.state;
    if (s && s.seq !== null && s.seq !== last) {
      last = s.seq;
      const ids = Object.keys(s.vehicles);
      window.drawn.push({t: s.t_s, layers: s.layers, plan: s.plan !== null, vehicles: ids.length,
        predicted: ids.filter((i) => s.vehicles[i].predicted).length, selected: ids.filter((i) => s.vehicles[i].selected).length,
        arrows: ids.filter((i) => window.hmi.project(i, "arrow") !== null).length});
    }
    requestAnimationFrame(frame);
  };
  requestAnimationFrame(frame);
}"""


def study_file(folder: Path) -> Path:
    (folder / "consent.txt").write_text("Taking part is voluntary. You may stop at any time.\n")
    f = folder / "gui2x2.toml"
    f.write_text(
        f'name = "gui2x2"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\norder = "williams"\n'
        '[factors]\nmode = ["automated", "cooperative"]\nlayers = ["on", "off"]\n'
        '[drives]\nscenarios = ["s2_sports_car"]\nset = ["duration_s=8"]\n'
        '[session]\nconsent = "consent.txt"\nbefore = ["ssq"]\nafter = ["ssq"]\nwithdrawn = "exclude"\n'
        '[questionnaires]\nafter_drive = ["comfort"]\n[pauses]\nafter_block_s = 600\n'
    )
    return f


def table(out: Path, name: str) -> list[dict]:
    return ds.dataset(out / name, format="parquet", partitioning="hive").to_table().to_pylist()


def answer(station: Station, title: str, keys: list[str]) -> None:
    """The participant answers the questionnaire titled ``title`` with the keys (a digit, Enter per item)."""
    page = station.participant
    page.wait_for_function(f"document.querySelector('h1')?.innerText === {json.dumps(title)}", timeout=30_000)
    for k in keys:
        page.keyboard.press(k)
        page.keyboard.press("Enter")
    page.wait_for_function(f"document.querySelector('h1')?.innerText !== {json.dumps(title)}", timeout=10_000)


def drive(station: Station, gui, number: int) -> list[dict]:
    """Start drive ``number``, wait until it is done, and return what the GUI drew during it."""
    gui.evaluate("window.drawn = []")
    station.page.click("#start")
    station.page.wait_for_function(ROW.format(number, "done"), timeout=120_000)
    return gui.evaluate("window.drawn")


def hold_the_break(station: Station, number: int) -> None:
    """After drive ``number``'s answers: the break is on both pages and refuses the next drive until
    the experimenter ends it early."""
    station.participant.wait_for_function("document.querySelector('h1#break')?.innerText === 'Break'", timeout=10_000)
    station.page.wait_for_selector("#break:not([hidden])", timeout=10_000)
    assert f"Break after drive {number}" in station.page.inner_text("#break-text")
    status, error = post(station.page, "/api/start", {})
    assert status == 400 and f"on a break after drive {number}" in error, error
    station.page.click("#endbreak")
    station.page.wait_for_selector("#break", state="hidden", timeout=10_000)


class Recorder:
    """LabRecorder's recording, closed on :meth:`close`. Its file is complete (the last chunks and
    the streams' footers written) only once the ``Recording`` is destroyed: its destructor joins the
    stream threads. ``del`` of the fixture's local name did not destroy it: a dict of the fixture's
    locals (a ``frame.f_locals`` snapshot, found with ``gc.get_referrers``) still held it, and the
    next test read a file whose last drive_end was still in the writer's buffer. Held here, the
    attribute is its only reference."""

    def __init__(self, recording) -> None:
        self.recording = recording

    def close(self) -> None:
        if self.recording is not None:
            self.recording.stop()
            self.recording = None  # the destructor: the threads joined, the footers written, the file closed
            gc.collect()


@dataclass
class Session:
    out: Path
    seen: dict[str, list[list[dict]]]
    """The GUI's frames of each drive, by its layers."""
    xdf: Path | None
    """LabRecorder's file of the whole session (None without the labrecorder package)."""


@pytest.fixture(scope="module")
def live(browser, tmp_path_factory) -> Session:
    """The session, once for the tests below; LabRecorder (its Python bindings) records the drives'
    LSL streams throughout, as a lab's recorder beside the console would."""
    tmp_path = tmp_path_factory.mktemp("gui2x2")
    session, zport = "gui2x2", headless.free_port()
    out = tmp_path / "out"
    hmi, url = start_hmi("--session", session, "--zenoh-port", str(zport), "--pointer-gaze", log=tmp_path / "hmi.log")
    station, recording = None, None
    seen: dict[str, list[list[dict]]] = {"on": [], "off": []}
    xdf = tmp_path / "session.xdf"
    try:
        try:
            import labrecorder
        except ImportError:
            xdf = None
        else:  # watching for the streams: each drive's service makes them anew under the same source ids
            recording = Recorder(
                labrecorder.Recording(str(xdf), [], watchfor=[f"source_id='coop-sim-{session}-{k}'" for k in ("events", "ego")])
            )
        # each drive waits for the recorder on its streams (up to a minute), so the file has it from its first step
        wait = ("--lsl-wait", "60") if recording is not None else ()
        station = Station(browser, tmp_path, session, zport, study_file(tmp_path), *wait)
        ctx, _driver, errors = open_driver(browser, with_token(url + "driver"), VIEWPORT)
        gui_ctx = browser.new_context(viewport={"width": 320, "height": 180}, device_scale_factor=1)
        gui = gui_ctx.new_page()
        gui.goto(with_token(url))
        gui.wait_for_function("window.hmi && window.hmi.state.ready", timeout=30_000)
        gui.evaluate(RECORD_JS)

        station.open("P01")
        station.participant.wait_for_selector("#agree", timeout=10_000)
        status, error = post(station.page, "/api/start", {})
        assert status == 400 and "P01 has not answered the consent yet" in error, error
        station.participant.click("#agree")
        answer(station, "Simulator sickness (SSQ)", ["1"] * SSQ_ITEMS)  # before the first drive
        conditions = [station.page.inner_text(f"#drives tr[data-drive='{n}']") for n in (1, 2, 3, 4)]
        for n, row in enumerate(conditions, 1):
            frames = drive(station, gui, n)
            seen["off" if "layers_off" in row else "on"].append(frames)
            answer(station, "Comfort", ["4"])
            if n < 4:
                hold_the_break(station, n)
        answer(station, "Simulator sickness (SSQ)", ["2"] + ["1"] * (SSQ_ITEMS - 1))  # after the last
        station.page.wait_for_function("document.getElementById('outcome').textContent.startsWith('Session complete')", timeout=10_000)

        station.open("P02")
        station.participant.wait_for_selector("#agree", timeout=10_000)
        station.participant.click("#agree")
        answer(station, "Simulator sickness (SSQ)", ["1"] * SSQ_ITEMS)
        drive(station, gui, 1)
        answer(station, "Comfort", ["6"])
        station.page.fill("#reason", "felt unwell and asked to stop")
        station.page.click("#withdraw")
        station.page.wait_for_function("document.getElementById('outcome').textContent.includes('withdrawn')", timeout=10_000)
        assert "left out of the analysis" in station.page.inner_text("#outcome")
        station.participant.wait_for_function("document.body.innerText.includes('The session has ended')", timeout=10_000)
        ctx.close()
        gui_ctx.close()
        assert not errors, errors
    finally:
        if recording is not None:
            recording.close()
        if station is not None:
            station.console.stop()
        hmi.stop()
    return Session(out, seen, xdf)


@pytest.mark.timeout(600)  # five live drives of 8 s at wall-clock pace, then the report
def test_a_2x2_session_with_consent_ssq_breaks_the_layers_and_a_withdrawal(live: Session, tmp_path: Path) -> None:
    out, seen = live.out, live.seen

    # the GUI: every scene of a layers-off drive drawn without a layer; the layers-on drives drew the plan
    assert len(seen["off"]) == len(seen["on"]) == 2, seen.keys()
    for frames in seen["off"]:
        # a loaded machine's software WebGL may draw a frame or two a second: enough to see the drive go by
        assert len(frames) >= 5 and max(f["t"] for f in frames) - min(f["t"] for f in frames) >= 3.0, "the GUI drew the drive"
        assert {f["layers"] for f in frames} == {"off"}
        assert not [f for f in frames if f["plan"] or f["predicted"] or f["selected"] or f["arrows"]], "no layer drawn"
        assert max(f["vehicles"] for f in frames) > 0, "the vehicles themselves are drawn"
    for frames in seen["on"]:  # the same scenario and variant with the layers: the plan, and the sports car's predicted cut-in
        assert {f["layers"] for f in frames} == {"on"} and sum(f["plan"] for f in frames) >= 3, "the plan is drawn with the layers"
        assert any(f["predicted"] and f["arrows"] for f in frames), "the prediction arrow is drawn with the layers"

    # the breaks: each ended early by the experimenter, in the session file and its notes
    p01 = json.loads((out / "sessions" / "P01.json").read_text())
    assert [(b["after_drive"], b["planned_s"], b["ended"]) for b in p01["breaks"]] == [(n, 600, "early") for n in (1, 2, 3)]
    assert sum("ended early by the experimenter" in n["text"] for n in p01["notes"]) == 3
    # the dataset: consent, the SSQ before and after, the withdrawal
    people = {p["participant"]: p for p in table(out, "participants")}
    assert (people["P01"]["consent"], people["P01"]["status"], people["P01"]["analysed"]) == ("agreed", "complete", True)
    assert (people["P02"]["status"], people["P02"]["status_reason"], people["P02"]["analysed"]) == (
        "withdrawn", "felt unwell and asked to stop", False)  # fmt: skip
    stages = {(r["participant"], r["stage"]) for r in table(out, "stage_responses") if r["questionnaire"] == "ssq"}
    assert stages == {("P01", "before"), ("P01", "after"), ("P02", "before")}
    drives = sorted((d["participant"], d["drive"], d["layers"], d["status"]) for d in table(out, "drives") if d["status"] == "done")
    assert [d[:2] for d in drives] == [("P01", n) for n in (1, 2, 3, 4)] + [("P02", 1)]

    report = Process("coop-sim", "study", "report", str(out), log=tmp_path / "report.log")
    assert report.proc.wait(timeout=300) == 0, report.output()
    report.stop()
    page = (out / "report" / "index.html").read_text()
    assert "Left out of the analysis (their data kept): P02 (withdrawn: felt unwell and asked to stop)" in page
    provenance = page[page.index("<h2>Provenance</h2>") :]
    assert "<th>participants</th><td>1</td>" in provenance and "4 finished, practice excluded" in provenance


def test_labrecorders_file_of_the_session_joins_the_dataset_by_participant_drive_and_attempt(live: Session) -> None:
    """The XDF LabRecorder wrote, read with pyxdf and cut into drives by ``coop_sim.study.xdf``
    (``docs/STUDY.md``'s recipe): every drive of the dataset has its start and end markers in the
    file, and the ego's samples between them are the drive's own ego table."""
    pytest.importorskip("labrecorder")
    pytest.importorskip("pyxdf")
    from coop_sim.study import xdf

    assert live.xdf is not None and live.xdf.stat().st_size > 0
    streams = xdf.load(live.xdf)
    assert all(s.get("footer", {}).get("info") for s in streams), "LabRecorder closed the file: every stream has its footer"
    assert sorted(s["info"]["name"][0] for s in streams) == ["CoopSimEgo", "CoopSimEvents"], "one stream each, kept across the drives"
    ego = table(live.out, "ego")
    done = sorted((d["participant"], d["drive"]) for d in table(live.out, "drives") if d["status"] == "done")
    for participant, number in done:
        found = xdf.drive_samples(streams, live.out, participant, number, "EgoState")
        assert found.start["participant"] == participant and found.start["drive"] == number and found.start["attempt"] == 1
        assert found.start["condition"] == found.row["condition"] and found.start["factor_layers"] == found.row["layers"]
        assert 8.0 - 0.2 <= found.t1 - found.t0 < 12.0, "8 s of simulation at wall-clock pace"
        rows = sorted((r["t_s"], r["speed_mps"]) for r in ego if (r["participant"], r["drive"]) == (participant, number))
        got = sorted((float(v[0]), float(v[7])) for v in found.values)  # the channels t_s ... speed_mps
        assert len(rows) > 70 and got == rows, f"{participant} drive {number}: the drive's every step, as in the dataset (float64 on LSL)"
