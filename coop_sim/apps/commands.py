"""The handlers of ``coop-sim``'s commands, one thin function per command (the parser is
:mod:`coop_sim.apps.cli`). Each imports what its command needs when it runs, so importing this
module stays cheap: ``coop-sim hmi`` and ``coop-sim report`` never load SUMO.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from coop_sim.contracts.errors import ScenarioError


def cmd_bridge(args: argparse.Namespace) -> int:
    from coop_sim.bridges.commands import run

    return run(args.bridge, args.bridge_args)


def cmd_run(args: argparse.Namespace) -> int:
    from coop_sim.apps.runner import Outputs, RunSpec, execute, planner_overrides, refuse_planner_without_planning

    outputs = Outputs(directory=Path(args.out), sumo=_sumo_outputs(args.sumo_output))
    overrides = planner_overrides(args.planner, args.set)
    refuse_planner_without_planning([args.mode], overrides)
    spec = RunSpec(args.scenario, args.mode, args.seed, overrides, outputs, args.transport, args.zenoh_port or None)
    summary = execute(spec).summary
    print(
        f"{args.scenario} [{args.mode}]: {summary['sim_time_s']:.1f} s simulated, peak decel "
        f"{summary['peak_decel_mps2']:.2f} m/s^2, collisions {summary['collisions']}, "
        f"{summary['real_time_factor']:.0f}x real time -> {args.out}/"
    )
    return 0


def _sumo_outputs(text: str | None) -> tuple[str, ...]:
    if not text:
        return ()
    from coop_sim.sim.sumo_files import parse_outputs

    return parse_outputs(text)


def _early_pool(args: argparse.Namespace, runs: int | None) -> Any:
    """The local engine's workers (``--jobs``, no more than ``runs`` if known), started before this
    process imports the batch's modules: they import theirs meanwhile
    (:meth:`coop_sim.apps.pool.Pool.prestarted`). pyarrow is spared its import of pandas in this
    process (:func:`coop_sim.results.parquet_io.skip_pandas`: the command never meets pandas)."""
    import contextlib

    from coop_sim.apps.pool import Pool

    if args.engine != "local":
        pool: Any = contextlib.nullcontext()
    else:
        pool = Pool.prestarted(args.jobs if runs is None else min(args.jobs, max(runs, 0)))
    from coop_sim.results.parquet_io import skip_pandas  # pyarrow: once the workers have started

    skip_pandas()
    return pool


def cmd_batch(args: argparse.Namespace) -> int:
    import signal

    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM stops the batch as Ctrl-C does
    scenarios = [s for s in args.scenarios.split(",") if s]
    modes = [m for m in args.modes.split(",") if m]
    outputs = _sumo_outputs(args.sumo_output)
    from coop_sim.apps.runner import planner_overrides

    overrides = planner_overrides(args.planner, args.set)
    with _early_pool(args, len(scenarios) * len(modes) * args.seeds) as pool:
        from coop_sim.apps.batch import run_batch

        return run_batch(
            scenarios,
            modes,
            args.seeds,
            Path(args.out),
            args.jobs,
            args.force,
            outputs,
            engine=args.engine,
            address=args.address,
            pool=pool,
            overrides=overrides,
        )


def cmd_export(args: argparse.Namespace) -> int:
    from coop_sim.apps.export import export_sumocfg

    cfg = export_sumocfg(args.scenario, Path(args.out), seed=args.seed, overrides=args.set or [])
    print(f"{cfg}: open it with `sumo-gui -c {cfg}`")
    return 0


def cmd_make_gaze(args: argparse.Namespace) -> int:
    from coop_sim.cosim.runs import record_session
    from coop_sim.cosim.sessions import session_path
    from coop_sim.human.session import write_session
    from coop_sim.scenario import loader

    for name in args.scenarios.split(","):
        sc = loader.load(name)
        session = record_session(sc)
        path = Path(args.out or gaze_sessions_dir()) / f"{sc.name}.gaze.jsonl"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_session(path, session)
        print(f"{path}: {len(session.messages)} messages; {session.description}")
    if not args.out:
        print(f"replay one with `coop-sim bridge replay FILE`; runs use the package's sessions ({session_path('NAME').parent})")
    return 0


def gaze_sessions_dir() -> Path:
    """Where ``coop-sim make-gaze`` writes without ``--out``: the user's data folder, never the package."""
    from coop_sim.paths import user_data_dir

    return user_data_dir() / "gaze"


def cmd_list(args: argparse.Namespace) -> int:
    from coop_sim.apps.listing import main as list_main

    return list_main(args.what)


def cmd_credentials(args: argparse.Namespace) -> int:
    from coop_sim.transport.credentials import main as credentials_main

    return credentials_main(args.credentials_args)


def cmd_report(args: argparse.Namespace) -> int:
    from coop_sim.contracts.columns import COMBINED_SUMMARY
    from coop_sim.evaluation.report import write_report

    dataset = Path(args.dataset)
    if not (dataset / COMBINED_SUMMARY).exists():
        raise ScenarioError(f"{dataset}: no {COMBINED_SUMMARY} (not a batch's output); run `coop-sim batch --out {dataset}` first")
    print(f"report: {write_report(dataset, command=f'coop-sim report {args.dataset}')}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    """A sweep file (scenarios, modes, seeds, parameter axes) as runs of a batch dataset."""
    import signal

    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM stops the sweep as Ctrl-C does
    with _early_pool(args, None) as pool:
        from coop_sim.apps.sweep import run_sweep

        return run_sweep(Path(args.file), Path(args.out), args.jobs, engine=args.engine, address=args.address, force=args.force, pool=pool)


def check_serve_args(args: argparse.Namespace) -> None:
    """The checks of ``coop-sim serve``'s numbers, before anything is imported or opened (the
    service's own constructors check them again)."""
    from coop_sim.apps.serve import MAX_WAIT_S, SPEEDS
    from coop_sim.hmi.scene import check_layers

    check_layers(args.layers, args.driver_layers, "--")

    lo, hi = SPEEDS
    for name, value, ok, fix in (
        ("--speed", args.speed, lo <= args.speed <= hi, f"a multiple of real time from {lo:g} to {hi:g}, e.g. --speed 1"),
        ("--scene-hz", args.scene_hz, 1.0 <= args.scene_hz <= 50.0, "give 1-50"),
        ("--wait", args.wait, 0 <= args.wait <= MAX_WAIT_S, f"seconds from 0 (start at once) to {MAX_WAIT_S:g}"),
        ("--clock-tolerance", args.clock_tolerance, args.clock_tolerance > 0, "seconds > 0, e.g. 0.5"),
    ):
        if not (math.isfinite(value) and ok):
            raise ValueError(f"serve {name} {value:g}: {fix}")


def cmd_serve(args: argparse.Namespace) -> int:
    import signal

    check_serve_args(args)
    from coop_sim.apps.runner import planner_overrides, refuse_planner_without_planning
    from coop_sim.apps.serve import serve

    overrides = planner_overrides(args.planner, args.set)
    refuse_planner_without_planning([args.mode], overrides)
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM stops as cleanly as Ctrl-C
    return serve(
        args.scenario, args.mode, session=args.session, zenoh_port=args.zenoh_port, speed=args.speed, scene_hz=args.scene_hz,
        repeat=args.repeat, seed=args.seed, overrides=list(overrides), out=Path(args.out) if args.out else None, wait_s=args.wait,
        display=display_spec(args.display), zenoh_config=args.zenoh_config, clock_tolerance_s=args.clock_tolerance, lsl=args.lsl,
        layers=args.layers, driver_layers=args.driver_layers, drive_info=args.drive_info, lsl_wait_s=args.lsl_wait,
    )  # fmt: skip


def display_spec(spec: str | None):  # type: ignore[no-untyped-def]
    from coop_sim.human.display import load_display

    return load_display(spec)


def cmd_hmi(args: argparse.Namespace) -> int:
    from coop_sim.apps.headless import free_port
    from coop_sim.hmi.web import run

    if args.port == 0:  # a free one: the addresses printed name it
        args.port = free_port()

    return run(
        host=args.host, port=args.port, replay=Path(args.replay) if args.replay else None, session=args.session, zenoh_port=args.zenoh_port,
        allowed_hosts=args.allow_host,
        display=display_spec(args.display), pointer_gaze=args.pointer_gaze, zenoh_config=args.zenoh_config,
    )  # fmt: skip


def study_runner(args: argparse.Namespace) -> Any:
    """The batch engine for ``coop-sim study simulate``: each drive's run as one run of a batch."""

    def run(runs: Any, root: Path) -> int:
        from coop_sim.apps.batch import run_specs
        from coop_sim.apps.runner import Outputs, RunSpec

        root = root.resolve()
        specs = [
            RunSpec(r.scenario, r.mode, r.seed, r.overrides, Outputs(batch=root, name=r.name, scenario_sha256=r.scenario_sha256))
            for r in runs
        ]
        return run_specs(specs, root, args.jobs, engine=args.engine, address=args.address, what="study")

    return run
