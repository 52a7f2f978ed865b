"""One run from the command line's point of view: a scenario name, a mode, a transport, an output directory."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from coop_sim.cosim.runs import default_source, run_mode, sumo_backend
from coop_sim.cosim.sessions import session_for
from coop_sim.human.session import write_session
from coop_sim.results.run_files import BatchLayout, RunKey, RunResult, param_column, value_at, write_result
from coop_sim.scenario import loader


@contextmanager
def _sumo_output_files(names: Sequence[str], near: Path) -> Iterator[dict[str, Path]]:
    """Temporary files for SUMO's outputs (moved into the run by the writer; removed if the run fails)."""
    from coop_sim.sim.sumo_files import SUMO_OUTPUTS

    if not names:
        yield {}
        return
    near.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".sumo-", dir=near))
    try:
        yield {n: tmp / SUMO_OUTPUTS[n] for n in names}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def execute(
    path: str,
    mode: str,
    seed: int | None,
    overrides: Sequence[str],
    *,
    transport: str = "inprocess",
    port: int | None = None,
    sumo_outputs: dict[str, Path] | None = None,
) -> RunResult:
    """Load and run one scenario (SUMO's own outputs, if asked, into ``sumo_outputs``' files). Over
    Zenoh, ``port`` None picks a free loopback port (two runs on one machine never collide)."""
    sc = loader.load(path, seed=seed, overrides=list(overrides))
    if sumo_outputs:
        from coop_sim.sim.sumo import SumoBackend

        def make_backend() -> Any:
            return SumoBackend(outputs=sumo_outputs)
    else:
        make_backend = sumo_backend
    if mode == "cooperative" and transport == "zenoh":
        from coop_sim.apps.bridge import bridged_source

        with tempfile.TemporaryDirectory() as tmp:
            file = Path(tmp) / f"{sc.name}.gaze.jsonl"
            write_session(file, session_for(sc, sumo_backend))
            with bridged_source(file, f"{sc.name}-{sc.seed}", port) as bridged:
                return run_mode(sc, mode, source=bridged.source, make_backend=make_backend)
    # the driver's session (for a variant, a reference run first) never writes SUMO outputs
    source = default_source(sc, sumo_backend) if mode == "cooperative" else None
    return run_mode(sc, mode, source=source, make_backend=make_backend)


def run_one(
    path: str,
    mode: str,
    out: Path,
    seed: int | None,
    overrides: list[str],
    transport: str = "inprocess",
    port: int | None = None,
    sumo_outputs: Sequence[str] = (),
) -> dict[str, Any]:
    """Load, run and write one scenario into ``out`` (SUMO's outputs into ``out/sumo/``); returns its summary row."""
    with _sumo_output_files(sumo_outputs, out) as files:
        result = execute(path, mode, seed, overrides, transport=transport, port=port, sumo_outputs=files)
        for src in files.values():
            (out / "sumo").mkdir(parents=True, exist_ok=True)
            shutil.move(src, out / "sumo" / src.name)
        write_result(result, out)
    return result.summary


def run_in_batch(
    path: str,
    key: RunKey,
    layout: BatchLayout,
    sumo_outputs: Sequence[str] = (),
    *,
    overrides: Sequence[str] = (),
    columns: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """One run of a batch, written into the batch's datasets (the summary last); returns its summary
    row. ``overrides`` as ``--set`` gives them; ``columns`` are added to the summary (a sweep's point)."""
    with _sumo_output_files(sumo_outputs, layout.root / "sumo") as files:
        result = execute(path, key.mode, key.seed, overrides, sumo_outputs=files)
        extra = dict(columns or {})
        for axis in str(extra.get("sweep_axes") or "").replace("+", ",").split(","):  # a sweep's axes: the value this run used
            if axis:
                value = value_at(result.scenario.resolved, axis)
                is_number = isinstance(value, int | float) and not isinstance(value, bool)
                extra.setdefault(param_column(axis), float(value) if is_number else None if value is None else str(value))
        result.summary.update(extra)
        layout.write(result, key, files)
    return result.summary
