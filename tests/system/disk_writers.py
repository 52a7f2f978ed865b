"""Every file writer of coop-sim once, on a full disk: run by ``tests/system/test_full_disk.py``
inside a mount namespace whose tmpfs at ``ROOT`` has no space left.

``python -m tests.system.disk_writers ROOT INPUTS``: each writer writes into ``ROOT/<writer>/``
(inputs that must exist first, e.g. SUMO's output files to move, are made in ``INPUTS``, on a disk
with room); prints one JSON object, per writer the error it raised and the files it left behind."""

from __future__ import annotations

import errno
import io
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tests.helpers import REPO


def session(out: Path, inputs: Path) -> None:
    from coop_sim.human.session import read_session, write_session

    write_session(out / "session.gaze.jsonl", read_session(REPO / "gaze" / "s2_sports_car.gaze.jsonl"))


def parquet(out: Path, inputs: Path) -> None:
    from coop_sim.results import parquet_io

    tab = parquet_io.table({"t_s": [0.1 * i for i in range(20_000)]}, {}, {})
    parquet_io.write_files([(out / "ego" / "ego.parquet", tab), (out / "summary" / "summary.parquet", tab)])


def sumo_outputs(out: Path, inputs: Path) -> None:
    from coop_sim.results.run_files import move_sumo_outputs

    src = inputs / "sumo"
    src.mkdir()
    (src / "fcd.xml").write_text(f"<!-- {src} -->\n<fcd-export>\n" + '    <timestep time="0.00"/>\n' * 4000 + "</fcd-export>\n")
    move_sumo_outputs({"fcd": src / "fcd.xml"}, out / "sumo")


def lane_changes(out: Path, inputs: Path) -> None:
    from coop_sim.sim.sumo_files import EgoLaneChanges, LaneChange

    changes = EgoLaneChanges(out / "ego_lanechanges.xml")
    for i in range(500):
        changes.add(LaneChange(time_s=0.1 * i, from_lane="e_0", to_lane="e_1", direction=1, speed_mps=30.0, pos_m=float(i)))
    changes.write()


def credentials(out: Path, inputs: Path) -> None:
    from coop_sim.transport import credentials as creds

    creds.make(out / "zenoh")


def markdown_block(out: Path, inputs: Path) -> None:
    from coop_sim.evaluation.tables import update_markdown_block

    update_markdown_block(out / "RESULTS.md", "table", "| a | b |\n" * 2000)


def contracts_js(out: Path, inputs: Path) -> None:
    from coop_sim.contracts import wire

    wire.main([str(out / "contracts.js")])


def network(out: Path, inputs: Path) -> None:
    from coop_sim.scenario.networks import NETWORKS, build

    build(NETWORKS["highway3"], out / "highway3.net.xml")


def export_sumocfg(out: Path, inputs: Path) -> None:
    from coop_sim.apps.export import export_sumocfg as export

    export("s1_truck_overtake", out / "export")


class StillPage:
    """The driver view's page as the capture sees it: one still frame (no browser: the file under
    test is the encoder's, written by the real ffmpeg)."""

    def __init__(self) -> None:
        from PIL import Image

        buf = io.BytesIO()
        Image.new("RGB", (64, 32), (40, 90, 160)).save(buf, format="PNG")
        self.png = buf.getvalue()

    def evaluate(self, script: str, arg: Any) -> None:
        pass

    def screenshot(self, type: str) -> bytes:
        return self.png


def video(out: Path, inputs: Path) -> None:
    from coop_sim.apps import capture

    clip = capture.Clip(path=out / "drive.mp4", start_s=0.0, end_s=4.0)
    capture._record(StillPage(), clip, capture.CaptureOptions(fps=30.0, width_px=64, height_px=32), capture._encoder())


WRITERS: dict[str, Callable[[Path, Path], None]] = {
    "session": session, "parquet": parquet, "sumo_outputs": sumo_outputs, "lane_changes": lane_changes, "credentials": credentials,
    "markdown_block": markdown_block, "contracts_js": contracts_js, "network": network, "export_sumocfg": export_sumocfg, "video": video,
}  # fmt: skip


def main(root: Path, inputs: Path) -> dict[str, dict[str, Any]]:
    results = {}
    for name, write in WRITERS.items():
        out, given = root / name, inputs / name
        out.mkdir()
        given.mkdir()
        try:
            write(out, given)
            error = None
        except OSError as exc:
            error = f"{type(exc).__name__} {errno.errorcode.get(exc.errno or 0, exc.errno)}: {exc}"
        except Exception as exc:
            error = f"{type(exc).__name__}: {exc}"
        left = sorted(str(p.relative_to(root)) for p in out.rglob("*") if not p.is_dir())
        results[name] = {"error": error, "left": left}
    return results


if __name__ == "__main__":
    print(json.dumps(main(Path(sys.argv[1]), Path(sys.argv[2]))))
