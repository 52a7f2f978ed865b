"""The co-simulation's LSL streams read by pylsl inlets, as LabRecorder reads them: a cooperative s2
drive's markers (start, press, selection, injection, cut-in, the ego's lane change, end) and the
ego's state per step, time-stamped on the LSL clock at the simulation clock; the ego's stream says
its samples pause (between drives), so an XDF reader keeps their stamps."""

from __future__ import annotations

import itertools
import json

import pytest

from coop_sim.cosim.runs import run_mode
from coop_sim.cosim.sessions import driver_source
from coop_sim.scenario import loader

pylsl = pytest.importorskip("pylsl")
from coop_sim.study.lsl_outlet import EGO_CHANNELS, EGO_NAME, MARKERS_NAME, LslOutlets  # noqa: E402


def inlet(name: str):
    found = pylsl.resolve_byprop("name", name, 1, 10.0)
    assert found, f"no LSL stream {name!r}"
    i = pylsl.StreamInlet(found[0], max_buflen=360)
    i.open_stream(timeout=10.0)
    return i


def pull_all(i, expected: int) -> tuple[list, list[float]]:
    samples, stamps = [], []
    for _ in range(200):  # each pull waits up to 0.1 s for what is still in flight
        chunk, ts = i.pull_chunk(timeout=0.1, max_samples=4096)
        samples += chunk
        stamps += ts
        if len(samples) >= expected and not chunk:
            break
    return samples, stamps


def test_markers_and_ego_state_on_the_lsl_clock_match_the_simulation() -> None:
    sc = loader.load("s2_sports_car")
    outlets = LslOutlets("test-study", sc.step_length_s)
    markers_in, ego_in = inlet(MARKERS_NAME), inlet(EGO_NAME)
    assert ego_in.info().nominal_srate() == pytest.approx(1 / sc.step_length_s) and ego_in.info().channel_count() == len(EGO_CHANNELS)
    # no samples between drives or while one is paused: a reader keeps the measured stamps (pyxdf does not dejitter them)
    assert ego_in.info().desc().child("synchronization").child_value("can_drop_samples") == "true"
    result = run_mode(sc, "cooperative", source=driver_source(sc), observers=(outlets,))
    steps = len(result.recorder.ego["t_s"])
    events = len(result.recorder.events["t_s"])
    markers, marker_ts = pull_all(markers_in, events + 2)
    ego, ego_ts = pull_all(ego_in, steps)
    # the inlets were open from the start: nothing lost, and on one host the clocks agree
    assert abs(markers_in.time_correction(timeout=5.0)) < 0.01
    decoded = [json.loads(m[0]) for m in markers]
    kinds = [m["kind"] for m in decoded]
    assert kinds[0] == "drive_start" and kinds[-1] == "drive_end" and len(decoded) == events + 2
    for kind in ("button", "selection", "injection", "cut_in_start", "lane_change_start"):
        assert kind in kinds, kind
    assert kinds == ["drive_start", *(str(k) for k in result.recorder.events["kind"]), "drive_end"]
    t0 = marker_ts[0]
    # an unpaced run is never late: every stamp is the start's plus the simulation time, to the microsecond
    assert all(abs(ts - t0 - m["t_s"]) < 1e-6 for ts, m in zip(marker_ts, decoded, strict=True))
    assert len(ego) == steps == len(ego_ts)
    assert all(abs(ts - t0 - row[0]) < 1e-6 for ts, row in zip(ego_ts, ego, strict=True))
    assert [row[0] for row in ego] == pytest.approx(result.recorder.ego["t_s"])
    assert [row[7] for row in ego] == pytest.approx(result.recorder.ego["speed_mps"])
    press = next(m for m in decoded if m["kind"] == "injection")
    assert press["vehicle_id"] == "sports_car" and press["direction"] in ("left", "right")
    outlets.close()


def test_the_live_service_publishes_its_drive_on_lsl_at_wall_clock_pace(tmp_path) -> None:
    """``coop-sim serve --lsl --lsl-wait --drive-info``: the streams appear with the service, the
    drive waits for a recorder on both (here the test's inlets, which a recorder finds some time
    after the streams appear), so nothing of it is lost: the markers from ``drive_start`` say which
    drive it is, the ego's samples start at the first step, and stamps are measured when each step
    is shown: in order, spanning the drive's simulation time at wall-clock pace, each arriving
    within a fraction of a second."""
    from coop_sim.apps import headless
    from tests.helpers import Process

    session, zport = f"lsl{headless.free_port()}", headless.free_port()
    info = {"participant": "P07", "drive": 3, "attempt": 2, "condition": "automated-layers_off", "factor_layers": "off"}
    cmd = ("coop-sim", "serve", "s2_sports_car", "--mode", "automated", "--session", session, "--zenoh-port", str(zport),
           "--set", "duration_s=4", "--wait", "0", "--lsl", "--lsl-wait", "60", "--out", str(tmp_path / "out"),
           "--drive-info", json.dumps(info))  # fmt: skip
    with Process(*cmd, log=tmp_path / "serve.log") as serve:
        serve.wait_for_output("waiting up to 60 s for a recorder on the LSL streams", timeout_s=60)
        inlets = []
        for name in (MARKERS_NAME, EGO_NAME):
            found = pylsl.resolve_bypred(f"name='{name}' and contains(source_id, '{session}')", 1, 30.0)
            assert found, serve.output()
            inlets.append(pylsl.StreamInlet(found[0], max_buflen=60))
            inlets[-1].open_stream(timeout=10.0)
        markers, ego = inlets
        serve.wait_for_output("a recorder is on both LSL streams", timeout_s=30)
        got: list[tuple[dict, float, float]] = []  # (marker, stamp, arrival on the local LSL clock)
        deadline = pylsl.local_clock() + 60
        while not got or got[-1][0]["kind"] != "drive_end":
            assert pylsl.local_clock() < deadline, serve.output()
            sample, ts = markers.pull_sample(timeout=0.5)
            if sample is not None:
                got.append((json.loads(sample[0]), ts, pylsl.local_clock()))
        samples, _ = pull_all(ego, 40)
        serve.wait_for_output("run 0:", timeout_s=30)
    assert got[0][0]["kind"] == "drive_start" and got[-1][0]["reason"] == "duration"
    assert {k: got[0][0][k] for k in info} == info and {k: got[-1][0][k] for k in info} == info
    assert [round(s[0], 6) for s in samples] == [round(0.1 * k, 6) for k in range(1, 41)], "every step's ego sample, from the first"
    # measured stamps: in the order shown, and never before the step was due (t_s after the start)
    stamps = [ts for _, ts, _ in got]
    assert all(b >= a for a, b in itertools.pairwise(stamps)), stamps
    assert all(ts - got[0][1] >= m["t_s"] - 0.02 for m, ts, _ in got), [(m["t_s"], ts - got[0][1]) for m, ts, _ in got]
    assert got[-1][1] - got[0][1] >= 4.0 - 0.11, "four seconds of simulation span at least four seconds of the LSL clock"
    assert all(-0.05 < arrival - ts < 0.5 for _, ts, arrival in got), [(m["kind"], arrival - ts) for m, ts, arrival in got]
