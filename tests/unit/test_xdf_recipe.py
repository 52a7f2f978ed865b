"""docs/STUDY.md's XDF recipe, run as written on an XDF file in LabRecorder's layout (written here
by the XDF 1.0 specification: a file header, one header, sample, clock-offset and footer chunk per
stream): the drive is found by its markers' participant, drive and attempt, the repeated drive's
earlier attempt is not taken, and the gaze samples inside the drive are the ones between its
markers, joined to the dataset's row of that drive. The functions the doc shows are the module's
(``coop_sim.study.xdf``), word for word. ``tests/system/test_study_live_2x2.py`` runs the same
functions on a file LabRecorder recorded."""

from __future__ import annotations

import json
import re
import struct
from pathlib import Path

import numpy as np
import pytest

from coop_sim.study import dataset

pyxdf = pytest.importorskip("pyxdf")

REPO = Path(__file__).resolve().parents[2]


def _chunk(tag: int, content: bytes) -> bytes:
    body = struct.pack("<H", tag) + content
    return struct.pack("<BQ", 8, len(body)) + body


def _varlen(n: int) -> bytes:
    return struct.pack("<BI", 4, n)


def write_xdf(path: Path, streams: list[dict]) -> None:
    """``streams``: name, type, format (``string`` or ``float32``), channels, srate, samples [(t, values)]."""
    out = [b"XDF:", _chunk(1, b'<?xml version="1.0"?><info><version>1.0</version></info>')]
    for sid, s in enumerate(streams, start=1):
        header = (f'<?xml version="1.0"?><info><name>{s["name"]}</name><type>{s["type"]}</type><channel_count>{s["channels"]}'
                  f'</channel_count><nominal_srate>{s["srate"]}</nominal_srate><channel_format>{s["format"]}</channel_format>'
                  f'<source_id>test-{sid}</source_id><created_at>0</created_at></info>')  # fmt: skip
        out.append(_chunk(2, struct.pack("<I", sid) + header.encode()))
    for sid, s in enumerate(streams, start=1):
        body = [struct.pack("<I", sid), _varlen(len(s["samples"]))]
        for t, values in s["samples"]:
            body.append(struct.pack("<Bd", 8, t))
            for v in values:
                body.append(_varlen(len(v.encode())) + v.encode() if s["format"] == "string" else struct.pack("<f", v))
        out.append(_chunk(3, b"".join(body)))
        for when in (s["samples"][0][0], s["samples"][-1][0]):
            out.append(_chunk(4, struct.pack("<Idd", sid, when, 0.0)))
        first, last = s["samples"][0][0], s["samples"][-1][0]
        footer = (f'<?xml version="1.0"?><info><first_timestamp>{first}</first_timestamp><last_timestamp>{last}</last_timestamp>'
                  f'<sample_count>{len(s["samples"])}</sample_count></info>')  # fmt: skip
        out.append(_chunk(6, struct.pack("<I", sid) + footer.encode()))
    path.write_bytes(b"".join(out))


def marker(t: float, kind: str, drive: int, attempt: int) -> tuple[float, list[str]]:
    info = {"participant": "P07", "drive": drive, "attempt": attempt, "condition": "cooperative", "study": "s"}
    return t, [json.dumps({**info, "kind": kind, "t_s": 0.0 if kind == "drive_start" else 20.0, "step": 0})]


def recipe(name: str = "xdf-recipe") -> str:
    doc = (REPO / "docs" / "STUDY.md").read_text()
    found = re.search(rf"<!-- {name} -->\n```python\n(.*?)```", doc, flags=re.S)
    assert found, f"docs/STUDY.md has the block {name}"
    return found[1]


def test_the_doc_shows_the_modules_functions_as_they_are() -> None:
    code = (REPO / "coop_sim" / "study" / "xdf.py").read_text()
    module = code[code.index("# xdf-recipe:begin\n") + len("# xdf-recipe:begin\n") : code.index("# xdf-recipe:end")]
    assert recipe("xdf-recipe-functions").strip() == module.strip()


def test_the_recipe_finds_the_drive_by_its_markers_and_joins_the_dataset(tmp_path: Path, capsys) -> None:
    events = [
        marker(100.0, "drive_start", 3, 1), (105.0, [json.dumps({"kind": "button", "t_s": 5.0, "step": 50})]),
        marker(110.0, "drive_end", 3, 1),  # aborted: the drive is repeated
        marker(200.0, "drive_start", 3, 2), marker(230.0, "drive_end", 3, 2),
        marker(300.0, "drive_start", 4, 1), marker(320.0, "drive_end", 4, 1),
    ]  # fmt: skip
    gaze = [(95.05 + 0.1 * k, [0.5, 0.25]) for k in range(2300)]  # 10 Hz from 95.05 s to 324.95 s
    write_xdf(tmp_path / "P07.xdf", [
        {"name": "CoopSimEvents", "type": "Markers", "format": "string", "channels": 1, "srate": 0, "samples": events},
        {"name": "Tobii", "type": "Gaze", "format": "float32", "channels": 2, "srate": 10, "samples": gaze},
    ])  # fmt: skip
    layout = dataset.StudyLayout(tmp_path / "study")
    dataset.write_drives(layout, "P07", [{"drive": d, "condition": "cooperative", "status": "done", "attempts": a} for d, a in ((3, 2), (4, 1))],
                         "0" * 64)  # fmt: skip
    code = recipe().replace('"P07.xdf"', repr(str(tmp_path / "P07.xdf"))).replace('"results/study"', repr(str(layout.root)))
    scope: dict = {}
    exec(compile(code, "docs/STUDY.md", "exec"), scope)
    found = scope["found"]
    assert found.row["attempts"] == 2 and (found.t0, found.t1) == (200.0, 230.0) and found.start["attempt"] == 2
    assert len(found.values) == len(found.stamps) == 300, "30 s of 10 Hz gaze between the second attempt's markers"
    assert np.allclose(found.values, [0.5, 0.25]) and found.stamps.min() >= 200.0 and found.stamps.max() <= 230.0
    assert "P07 drive 3 (cooperative, attempt 2): 300 gaze samples, 30.0 s" in capsys.readouterr().out
