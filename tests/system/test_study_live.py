"""A 4-participant study through the driver station's real processes: the study console (live
runner: each drive a ``coop-sim serve`` with ``--lsl``), the HMI with the pointer as gaze, and in
Chromium the console's page, the participant's page and the driver view. For each participant the
experimenter enters the code and starts the drives in the participant's order (a Williams square
over 2 conditions: AB, BA, AB, BA); in cooperative drives the pointer follows the sports car and the
space key presses (the console shows the injection while the drive runs, from the service's LSL
markers); after each drive the participant answers with the keys. The console of participant P03
is killed mid-drive; the same command resumes the session, the drive is marked interrupted and
repeated. The dataset then holds every drive and every answer once, the square is balanced, and
``study report --videos 1`` renders with its figures and links a captured video of P01's press."""

from __future__ import annotations

import collections
import re
import signal
import time
from pathlib import Path

import pyarrow.dataset as ds
import pytest

from coop_sim.apps import headless
from coop_sim.human.display import load_display
from tests.helpers import Process, start_hmi, wait_until, with_token
from tests.system.test_driver import open_driver

#: How long a page may take to show what the test waits for (ms): a deadline, never a pace; a drive
#: on a machine with several runnable processes per core has shown its injection 20 s late
DEADLINE_MS = 90_000
#: Three small panels: the software-rendered view draws its frames on a loaded machine too.
VIEWPORT = {"width": 768, "height": 144}

REPO = Path(__file__).resolve().parents[2]
CODES = ("P01", "P02", "P03", "P04")
#: The comfort item, then (after each block: one drive here) the nine acceptance differentials.
ANSWERS = {"comfort": [3], "van_der_laan": [1, 2, 5, 1, 1, 4, 2, 5, 3]}
TITLES = {"comfort": "Comfort", "van_der_laan": "Acceptance of the system"}
ROW = "document.querySelector(\"#drives tr[data-drive='{}']\")?.className === '{}'"


def study_file(folder: Path) -> Path:
    f = folder / "live.toml"
    f.write_text(
        f'name = "live"\nquestionnaire_dir = "{REPO / "studies" / "questionnaires"}"\norder = "williams"\n'
        '[factors]\nmode = ["automated", "cooperative"]\n'
        '[drives]\nscenarios = ["s2_sports_car"]\nset = ["duration_s=12"]\n'
        '[questionnaires]\nafter_drive = ["comfort"]\nafter_block = ["van_der_laan"]\n'
    )
    return f


def point_at_the_sports_car_and_press(page, model) -> float:
    """Keep the pointer on the sports car and press the space key once the drive is 1.3 s in and
    the pointer has been on the car for half a second of the drive (gaze to select with)."""
    end = time.monotonic() + 90
    aimed_at, st, last_t = None, {}, None
    while time.monotonic() < end:
        st = page.evaluate("({t: window.driver.state.t_s, ego: window.driver.state.ego, shown: window.driver.state.shown})")
        if last_t is None or st["t"] is None or st["t"] < last_t:  # the view still shows the last drive's end, or this one began
            aimed_at = None
        last_t = st["t"]
        car = next((v for v in st["shown"] or [] if v["id"] == "sports_car"), None)
        if car is not None and st["ego"] is not None:
            ego = st["ego"]
            hit = model.project((car["s_m"], car["d_m"], 0.75), ego["s_m"], ego["d_m"], ego["yaw_rad"])
            if hit is not None:
                where = page.evaluate("([p, x, y]) => window.driver.pagePixel(p, x, y)", list(hit))
                page.mouse.move(where["x"], where["y"])
                aimed_at = st["t"] if aimed_at is None else aimed_at
        if aimed_at is not None and st["t"] is not None and st["t"] >= max(1.3, aimed_at + 0.5):
            page.keyboard.press("Space")
            return float(st["t"])
        time.sleep(0.05)  # leave the browser the CPU to draw
    raise AssertionError(
        f"no press: the sports car was never on the driver view long enough (last state: t {st.get('t')}, aimed at {aimed_at})"
    )


class Station:
    """The console's process (the same command each time it is started) and its two pages."""

    def __init__(self, browser, tmp_path: Path, session: str, zport: int) -> None:
        self.port, self.tmp, self.starts = headless.free_port(), tmp_path, 0
        self.args = ("coop-sim", "study", "console", str(study_file(tmp_path)), "--out", str(tmp_path / "out"), "--port", str(self.port),
                     "--runner", "live", "--session", session, "--zenoh-port", str(zport), "--lsl")  # fmt: skip
        self.base = f"http://127.0.0.1:{self.port}"
        self.page, self.participant = browser.new_page(), browser.new_page()
        self.console = self.start()

    def start(self) -> Process:
        self.starts += 1
        proc = Process(*self.args, log=self.tmp / f"console{self.starts}.log")
        try:
            headless.wait_http(self.base + "/api/state", timeout_s=60)
        except RuntimeError:
            proc.stop()
            raise AssertionError(proc.output()) from None
        self.page.goto(self.base + "/")
        self.participant.goto(self.base + "/participant")
        return proc

    def open(self, code: str) -> str:
        if self.page.is_visible("#session"):  # the last participant's session: closed for the next one
            self.page.click("#close")
        self.page.fill("#code", code)
        self.page.click("#open")
        self.page.wait_for_function(f"document.getElementById('who').innerText.includes('{code} (participant')", timeout=DEADLINE_MS)
        return self.page.inner_text("#who")

    def answer(self, drive: int, questionnaires: list[str]) -> None:
        """The participant answers what follows ``drive`` with the keys (digit, Enter per item)."""
        self.page.wait_for_function(ROW.format(drive, "done"), timeout=120_000)
        for q in questionnaires:
            self.participant.wait_for_function(f"document.querySelector('h1')?.innerText === '{TITLES[q]}'", timeout=DEADLINE_MS)
            for position in ANSWERS[q]:
                self.participant.keyboard.press(str(position))
                self.participant.keyboard.press("Enter")
        wait_until(
            lambda: self.participant.evaluate("!document.getElementById('item-1')"), DEADLINE_MS / 1000, f"drive {drive}'s answers taken"
        )

    def crash(self) -> None:
        """SIGKILL, as a power cut or a crash would: no chance to write anything more."""
        self.console.proc.send_signal(signal.SIGKILL)
        self.console.proc.wait(timeout=30)
        self.console.stop()


@pytest.mark.timeout(900)  # 9 live drives of 12 s at wall-clock pace, then the report and its video
def test_a_four_participant_study_at_the_driver_station(browser, tmp_path: Path) -> None:
    session, zport = "livestudy", headless.free_port()
    out = tmp_path / "out"
    hmi, url = start_hmi("--session", session, "--zenoh-port", str(zport), "--pointer-gaze", log=tmp_path / "hmi.log")
    model = load_display("paper3")
    presses: dict[str, float] = {}
    station = None
    try:
        station = Station(browser, tmp_path, session, zport)
        ctx, driver, errors = open_driver(browser, with_token(url + "driver"), VIEWPORT)
        for code in CODES:
            who = station.open(code)
            modes = [station.page.inner_text(f"#drives tr[data-drive='{n}']") for n in (1, 2)]
            for n, row in enumerate(modes, 1):
                if code == "P03" and n == 2:  # killed mid-drive, resumed by the same command, repeated
                    station.page.click("#start")
                    station.page.wait_for_function(ROW.format(2, "running"), timeout=DEADLINE_MS)
                    # the drive is under way on the driver view (the last drive ended at 12 s)
                    driver.wait_for_function("window.driver.state.t_s > 1 && window.driver.state.t_s < 11", timeout=60_000)
                    station.crash()
                    station.console = station.start()
                    station.open(code)
                    station.page.wait_for_function(ROW.format(2, "interrupted"), timeout=DEADLINE_MS)
                    station.page.click("#drives tr[data-drive='2'] button")  # repeat
                else:
                    station.page.click("#start")
                if "cooperative" in row:
                    presses[code] = point_at_the_sports_car_and_press(driver, model)
                    # live, from the service's LSL markers: the injection on the console while the drive runs
                    station.page.wait_for_function("document.getElementById('feedback').innerText.includes('injection sports_car')",
                                                   timeout=DEADLINE_MS)  # fmt: skip
                station.answer(n, ["comfort", "van_der_laan"])
            assert f"{code} (participant {CODES.index(code) + 1}" in who, who
        ctx.close()
        assert not errors, errors
    finally:
        if station is not None:
            station.console.stop()
        hmi.stop()

    def table(name: str) -> list[dict]:
        return ds.dataset(out / name, format="parquet", partitioning="hive").to_table().to_pylist()

    drives = table("drives")
    assert sorted((d["participant"], d["drive"], d["status"]) for d in drives) == [(c, n, "done") for c in CODES for n in (1, 2)]
    orders = {c: [d["mode"] for d in sorted(drives, key=lambda d: d["drive"]) if d["participant"] == c] for c in CODES}
    assert {c: tuple(o) for c, o in orders.items()} == {
        "P01": ("automated", "cooperative"), "P02": ("cooperative", "automated"),
        "P03": ("automated", "cooperative"), "P04": ("cooperative", "automated"),
    }, orders  # fmt: skip
    # balanced: every condition in every position equally often, and after every other equally often
    assert collections.Counter((i, m) for o in orders.values() for i, m in enumerate(o)) == {
        (0, "automated"): 2, (0, "cooperative"): 2, (1, "automated"): 2, (1, "cooperative"): 2}  # fmt: skip
    assert sorted((p["participant"], p["order_group"]) for p in table("participants")) == [("P01", 0), ("P02", 1), ("P03", 0), ("P04", 1)]
    assert sorted(p.name for p in (out / "live" / "P03" / "drive=2").iterdir()) == ["attempt=1", "attempt=2"]
    summaries = table("summary")
    assert sorted((s["participant"], s["drive"], s["status"]) for s in summaries) == [(c, n, "ok") for c in CODES for n in (1, 2)]
    responses = table("responses")
    got = collections.Counter((r["participant"], r["drive"], r["questionnaire"], r["item"]) for r in responses)
    assert set(got.values()) == {1} and len(got) == len(CODES) * 2 * 10, "every answer once"
    assert all(r["position"] == ANSWERS[r["questionnaire"]][r["item"] - 1] and not r["synthetic"] for r in responses)
    events = table("events")
    injections = sorted((e["participant"], e["drive"], e["vehicle_id"]) for e in events if e["kind"] == "injection")
    cooperative = sorted((c, orders[c].index("cooperative") + 1, "sports_car") for c in CODES)
    assert injections == cooperative, injections
    buttons = sorted((e["participant"], e["t_s"]) for e in events if e["kind"] == "button")
    assert [c for c, _ in buttons] == list(CODES), f"one press each, in the cooperative drive: {buttons}"
    # the page shows the scene it last drew: on a loaded machine the press lands later than its t there
    assert all(presses[c] <= t for c, t in buttons), (buttons, presses)

    report = Process("coop-sim", "study", "report", str(out), "--videos", "1", "--video-seconds", "0.5", "--video-fps", "10",
                     "--video-size", "320x60", log=tmp_path / "report.log")  # fmt: skip
    assert report.proc.wait(timeout=300) == 0, report.output()
    report.stop()
    page = (out / "report" / "index.html").read_text()
    assert page.count('<svg xmlns="http://www.w3.org/2000/svg"') >= 4, "the paired figures"
    assert 'class="synthetic"' not in page, "a study of people is not marked synthetic"
    links = re.findall(r'<a href="(videos/[^"]+)">drive (\d+), press at ([\d.]+) s</a>', page)
    p01_drive = orders["P01"].index("cooperative") + 1
    assert [(h, int(d)) for h, d, _ in links] == [(f"videos/P01-drive{p01_drive}-press1.mp4", p01_drive)], links
    video = out / "report" / links[0][0]
    assert f"{video}: 11 frames at 10/s (320x60)" in report.output()
    assert video.stat().st_size > 1000
