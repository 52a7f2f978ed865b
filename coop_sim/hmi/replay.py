"""A finished run as HMI scenes: the replay mode of the HMI (``coop-sim hmi --replay RUN_DIR``).

The run directory's Parquet files (``ego``, ``vehicles``, ``events``, ``summary``) are turned into
the same ``coop.scene/1`` messages the co-simulation service publishes live, one per recorded step,
plus the press feedback the driver got (the run's ``feedback`` events). A directory that is not a
finished run raises :class:`RunDirError` with what is wrong and what to pass instead.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

from coop_sim.contracts.columns import RUN_TABLES as RUN_FILES
from coop_sim.contracts.errors import RunDirError
from coop_sim.contracts.wire import FEEDBACK_SCHEMA, REPLAY_SCHEMA
from coop_sim.hmi.scene import scene_message
from coop_sim.results import parquet_io
from coop_sim.world.road import corridor_from_dict

#: Events shown as marks on the replay timeline.
TIMELINE_EVENTS = ("button", "feedback", "cut_in_start", "lane_change_start", "collision")


def _check_run_dir(run_dir: Path) -> None:
    if not run_dir.exists():
        raise RunDirError(
            f"{run_dir}: no such directory; pass the directory of one finished run, e.g. results/run/scenario=s2_sports_car/mode=cooperative/seed=0"
        )
    if not run_dir.is_dir():
        raise RunDirError(
            f"{run_dir}: not a directory; pass the directory that holds the run's summary.parquet, ego.parquet, vehicles.parquet and events.parquet"
        )
    runs = sorted(run_dir.glob("scenario=*/mode=*/seed=*/summary.parquet"))
    if runs and not (run_dir / "ego.parquet").exists():
        example = runs[0].parent
        raise RunDirError(f"{run_dir}: a batch dataset of {len(runs)} runs, not one run; pass one run's directory, e.g. {example}")
    if (run_dir / "summary.parquet").exists():
        try:
            status = parquet_io.first_value(run_dir / "summary.parquet", "status")
        except Exception as exc:
            raise RunDirError(f"{run_dir / 'summary.parquet'}: not a readable Parquet file ({exc})") from exc
        if status == "failed":
            error = parquet_io.first_value(run_dir / "summary.parquet", "error")
            raise RunDirError(f"{run_dir}: this run failed and has nothing to replay ({error}); run it again with `coop-sim run`")
    missing = [f"{n}.parquet" for n in RUN_FILES if not (run_dir / f"{n}.parquet").exists()]
    if missing:
        raise RunDirError(
            f"{run_dir}: not a finished run, {', '.join(missing)} missing; pass a directory written by `coop-sim run --out DIR` or one run of a batch"
        )


def _rows(columns: dict[str, list[Any]]) -> list[dict[str, Any]]:
    keys = list(columns)
    return [dict(zip(keys, vals, strict=True)) for vals in zip(*columns.values(), strict=True)]


def load_replay(run_dir: Path) -> dict[str, Any]:
    """The run as ``{"schema": "coop.replay/1", "frames": [scene, ...], "feedback": [...], ...}``."""
    run_dir = Path(run_dir)
    _check_run_dir(run_dir)
    try:
        meta = parquet_io.read_metadata(run_dir / "ego.parquet")
        ego = _rows(parquet_io.read_columns(run_dir / "ego.parquet"))
        vehicles = parquet_io.read_columns(run_dir / "vehicles.parquet")
        events = _rows(parquet_io.read_columns(run_dir / "events.parquet"))
        summary = _rows(parquet_io.read_columns(run_dir / "summary.parquet"))[0]
    except Exception as exc:
        raise RunDirError(f"{run_dir}: the run's Parquet files cannot be read ({type(exc).__name__}: {exc}); run it again") from exc
    if "coop_sim.corridor" not in meta:
        raise RunDirError(
            f"{run_dir}: written by an older coop-sim without the road geometry the HMI needs; run it again with this version"
        )
    corridor = corridor_from_dict(meta["coop_sim.corridor"])
    size = meta.get("coop_sim.ego_size_m", {})
    threshold = float(meta.get("coop_sim.display_threshold", 0.5))
    by_t: dict[float, list[dict[str, Any]]] = defaultdict(list)
    for row in _rows(vehicles):
        by_t[row["t_s"]].append(row)
    name, mode = str(summary["scenario"]), str(summary["mode"])
    frames = [
        scene_message(
            seq=i,
            t_s=e["t_s"],
            scenario=name,
            mode=mode,
            corridor=corridor,
            ego={**size, **e},
            vehicles=by_t.get(e["t_s"], []),
            bridge_online=None,
            threshold=threshold,
            published_unix_ms=0.0,
        )
        for i, e in enumerate(ego)
    ]
    feedback = [{"schema": FEEDBACK_SCHEMA, **json.loads(ev["detail"])} for ev in events if ev["kind"] == "feedback"]
    marks = [{"t_s": ev["t_s"], "kind": ev["kind"], "vehicle_id": ev["vehicle_id"]} for ev in events if ev["kind"] in TIMELINE_EVENTS]
    return {
        "schema": REPLAY_SCHEMA,
        "run_dir": str(run_dir),
        "scenario": name,
        "mode": mode,
        "seed": summary.get("seed"),
        "duration_s": ego[-1]["t_s"] if ego else 0.0,
        "frames": frames,
        "feedback": feedback,
        "marks": marks,
    }
