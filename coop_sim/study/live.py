"""Running one drive of a live session as a process the console owns.

``headless``: the drive as ``coop-sim run`` (the scenario's own virtual driver in cooperative
drives; a pilot of the protocol, or a test). ``live``: the drive as ``coop-sim serve`` at wall-clock
pace for a person at the driver station (the HMI, with the pointer or an eye tracker's bridge,
runs beside it for the whole session; ``docs/STUDY.md``). Either writes the drive's run files into
its attempt folder ``OUT/live/<code>/drive=N/attempt=K/``. A drive's process dies with the console
(Linux: the parent-death signal), so a console killed mid-drive leaves no drive running.
"""

from __future__ import annotations

import ctypes
import json
import signal
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coop_sim.contracts.columns import RUN_TABLES
from coop_sim.human.session import SESSION_FILE
from coop_sim.study.design import Drive

_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    except (OSError, AttributeError):  # not Linux: the drive outlives a killed console
        pass


@dataclass(frozen=True, slots=True, kw_only=True)
class RunnerConfig:
    kind: str = "headless"
    session: str = "study"
    zenoh_port: int = 7447
    display: str | None = None
    lsl: bool = False
    """live: the service publishes its events and the ego's state on LSL (``coop-sim serve --lsl``)."""
    lsl_wait_s: float = 0.0
    """live, with ``lsl``: each drive waits up to this long for a recorder on its streams (``serve --lsl-wait``)."""


def attempt_dir(root: Path, code: str, drive: int, attempt: int) -> Path:
    return root / "live" / code / f"drive={drive}" / f"attempt={attempt}"


def command(config: RunnerConfig, drive: Drive, out: Path, info: Mapping[str, Any] | None = None) -> list[str]:
    """The drive's command line. Live, the drive's condition reaches the service: ``--layers`` (the
    GUI's layers factor), ``--driver-layers`` (the study's ``[drives] driver_layers``, in a drive
    whose layers are on) and ``--drive-info`` (``info``: what identifies the drive, on its LSL
    markers). Headless (``coop-sim run``) nobody watches a GUI, so the layers have no effect there:
    a headless console is a pilot of the protocol, not of the layers factor."""
    cli = [sys.executable, "-m", "coop_sim.apps.cli"]
    what = [drive.scenario, "--mode", drive.condition.mode, "--seed", str(drive.seed), "--out", str(out)]
    what += [a for o in drive.overrides for a in ("--set", o)]
    if config.kind == "headless":
        return [*cli, "run", *what]
    display = ["--display", config.display] if config.display else []
    lsl = ["--lsl", *(["--lsl-wait", f"{config.lsl_wait_s:g}"] if config.lsl_wait_s > 0 else [])] if config.lsl else []
    layers = drive.condition.layers
    study = ["--layers", layers, "--driver-layers", drive.driver_layers if layers == "on" else "off"]
    study += ["--drive-info", json.dumps(dict(info or {}), sort_keys=True)]
    return [
        *cli, "serve", *what, "--session", config.session, "--zenoh-port", str(config.zenoh_port), "--wait", "600", *display, *lsl, *study,
    ]  # fmt: skip


def _run_folder(config: RunnerConfig, out: Path) -> Path:
    return out if config.kind == "headless" else out / "run=0"  # ``serve`` writes ``run=0/`` below its ``--out``


def run_files(config: RunnerConfig, out: Path) -> dict[str, Path] | None:
    """The finished run's files, or None if incomplete."""
    folder = _run_folder(config, out)
    files = {t: folder / f"{t}.parquet" for t in RUN_TABLES}
    return files if all(p.exists() for p in files.values()) else None


def session_file(config: RunnerConfig, out: Path) -> Path:
    """The driver's input the run used (absent in automated drives)."""
    return _run_folder(config, out) / SESSION_FILE


class DriveProcess:
    """One drive's process: poll, pause (SIGSTOP), resume (SIGCONT), stop."""

    def __init__(self, config: RunnerConfig, drive: Drive, out: Path, info: Mapping[str, Any] | None = None) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self.config, self.drive, self.out = config, drive, out
        self.log = out / "drive.log"
        with self.log.open("wb") as log:
            self.proc = subprocess.Popen(
                command(config, drive, out, info), stdout=log, stderr=subprocess.STDOUT, preexec_fn=_die_with_parent
            )
        self.paused = False

    def poll(self) -> int | None:
        return self.proc.poll()

    def pause(self) -> None:
        if self.proc.poll() is None and not self.paused:
            self.proc.send_signal(signal.SIGSTOP)
            self.paused = True

    def resume(self) -> None:
        if self.proc.poll() is None and self.paused:
            self.proc.send_signal(signal.SIGCONT)
            self.paused = False

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the drive (SIGINT as Ctrl-C, then SIGKILL after ``timeout_s``)."""
        if self.proc.poll() is not None:
            return
        self.resume()
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()

    def error_text(self) -> str:
        lines = self.log.read_text(errors="replace").strip().splitlines() if self.log.exists() else []
        return lines[-1] if lines else f"exit code {self.proc.returncode}"
