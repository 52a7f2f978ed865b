"""One run from the command line's point of view: a scenario name, a mode, a transport, an output directory."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from coop_sim.cosim.runs import run_mode, sumo_backend
from coop_sim.cosim.sessions import session_for
from coop_sim.human.session import write_session
from coop_sim.results.run_files import write_result
from coop_sim.scenario import loader


def run_one(
    path: str, mode: str, out: Path, seed: int | None, overrides: list[str], transport: str = "inprocess", port: int | None = None
) -> dict[str, Any]:
    """Load, run and write one scenario; returns its summary row. Over Zenoh, ``port`` None picks a
    free loopback port (two runs on one machine never collide)."""
    sc = loader.load(path, seed=seed, overrides=overrides)
    if mode == "cooperative" and transport == "zenoh":
        from coop_sim.apps.bridge import bridged_source

        with tempfile.TemporaryDirectory() as tmp:
            file = Path(tmp) / f"{sc.name}.gaze.jsonl"
            write_session(file, session_for(sc, sumo_backend))
            with bridged_source(file, f"{sc.name}-{sc.seed}", port) as bridged:
                result = run_mode(sc, mode, source=bridged.source)
    else:
        result = run_mode(sc, mode)
    write_result(result, out)
    return result.summary
