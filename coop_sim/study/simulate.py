"""``coop-sim study simulate``: the whole protocol headless, with a virtual cohort.

Each virtual participant (``V01``, ``V02``, ...) takes its order group from the study's scheme and
a style from the study's ``[cohort] styles`` (cycled). Every drive is a run of the batch engine
(:class:`DriveRun`, handed to the caller's runner: the local pool or Ray), into ``OUT/batch/``; runs
that are the same for several participants (an automated drive of the same scenario and seed) are
run once. The dataset is then assembled from the batch (:mod:`coop_sim.study.dataset`), with the
answers of the response model (:mod:`coop_sim.study.responses`), every row marked ``synthetic``.
Running the same command again resumes: finished runs are not redone.

Styles: ``plain`` is the scenario's own virtual driver of cooperative mode (the same press for
every participant of that style); ``early``, ``late``, ``never``, ``wrong_vehicle``, ``twice`` are
the virtual participants of :mod:`coop_sim.human.participant`, each participant with its own draws
(who presses, when, on whom). A cooperative drive's overrides come from :func:`style_overrides`.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coop_sim.contracts.columns import Mode
from coop_sim.contracts.errors import ScenarioError
from coop_sim.human.participant import STYLES as DRIVER_STYLES
from coop_sim.results import parquet_io
from coop_sim.results.run_files import BatchLayout, RunKey
from coop_sim.scenario import loader as scenario_loader
from coop_sim.study import dataset, responses
from coop_sim.study.design import Drive, condition_order, schedule
from coop_sim.study.model import STYLES, Study

#: Seconds a virtual participant takes per questionnaire item (the session's timeline only).
SECONDS_PER_ITEM = 6.0


@dataclass(frozen=True, slots=True)
class DriveRun:
    """One run of the engine: ``name`` is its scenario partition in the batch (the scenario, or
    ``S~style-pN`` when the participant's style changes the run)."""

    name: str
    scenario: str
    mode: str
    seed: int
    overrides: tuple[str, ...]
    scenario_sha256: str

    @property
    def key(self) -> RunKey:
        return RunKey(self.name, self.mode, self.seed)


@dataclass(frozen=True, slots=True)
class VirtualParticipant:
    number: int
    code: str
    style: str


Runner = Callable[[Sequence[DriveRun], Path], int]
"""Runs what is not done of the runs into the batch at the path (an engine); returns the exit code."""


def cohort(study: Study, participants: int) -> list[VirtualParticipant]:
    if participants < 1:
        raise ScenarioError(f"--participants {participants}: give at least 1")
    return [VirtualParticipant(k, f"V{k:02d}", study.styles[(k - 1) % len(study.styles)]) for k in range(1, participants + 1)]


def style_overrides(style: str, participant: int) -> tuple[str, ...]:
    """The scenario overrides that make a cooperative drive this style's: ``plain``, none (every
    participant of it drives as the scenario's driver does); another style, the scenario's
    ``[driver]`` of that style with the participant's own draws."""
    if style == "plain":
        return ()
    if style in DRIVER_STYLES:
        return (f"driver.style={style}", f"driver.participant={participant}")
    raise ScenarioError(f"style {style!r}: unknown; use one of {', '.join(STYLES)}")


def drive_run(p: VirtualParticipant, drive: Drive, hashes: dict[str, str]) -> DriveRun:
    mode = drive.condition.mode
    style = style_overrides(p.style, p.number) if mode == Mode.COOPERATIVE else ()
    name = drive.scenario if not style else f"{drive.scenario}~{p.style}-p{p.number}"
    if drive.overrides:  # the study's overrides make other runs than the scenario's own
        tag = zlib.crc32("\n".join(drive.overrides).encode())
        name = f"{name}~set{tag:08x}"
    return DriveRun(name, drive.scenario, mode, drive.seed, (*drive.overrides, *style), hashes[drive.scenario])


def plan(study: Study, people: Sequence[VirtualParticipant]) -> tuple[dict[str, list[Drive]], list[DriveRun]]:
    """Every participant's schedule and the distinct runs they need, in first-needed order."""
    names = {*study.scenarios, *([study.practice.scenario] if study.practice else [])}
    hashes = {s: scenario_loader.load(s).file_sha256 for s in names}
    schedules = {p.code: schedule(study, p.number) for p in people}
    runs: dict[RunKey, DriveRun] = {}
    for p in people:
        for d in schedules[p.code]:
            r = drive_run(p, d, hashes)
            runs.setdefault(r.key, r)
    return schedules, list(runs.values())


def _summary(batch: BatchLayout, key: RunKey) -> dict[str, Any]:
    path = batch.path("summary", key)
    if not path.exists():
        return {"status": "missing", "error": "the run did not finish"}
    cols = parquet_io.read_columns(path)
    return {k: v[0] for k, v in cols.items()}


def _drive_row(p: VirtualParticipant, d: Drive, group: int, run: DriveRun, summary: dict[str, Any], start_s: float) -> dict[str, Any]:
    ok = summary.get("status") == "ok"
    return {
        "drive": d.number, "block": d.block, "condition": d.condition.label, "mode": d.condition.mode, "layers": d.condition.layers,
        "scenario": d.scenario, "seed": d.seed, "repetition": d.repetition, "practice": d.practice,
        "status": "done" if ok else "interrupted" if summary.get("status") == "missing" else "failed", "attempts": 1, "run": run.key.label(), "error": None if ok else str(summary.get("error")),
        "order_group": group, "questionnaires": ",".join(d.questionnaires), "synthetic": True,
        "session_start_s": start_s, "session_end_s": start_s + float(summary.get("sim_time_s") or 0.0),
        "wall_time_s": summary.get("wall_time_s"), "started_at": None,
    }  # fmt: skip


def assemble_participant(
    study: Study, layout: dataset.StudyLayout, p: VirtualParticipant, drives: list[Drive], hashes: dict[str, str]
) -> None:
    """One virtual participant's drives, answers and row, from the engine's batch."""
    batch = BatchLayout(layout.batch)
    group, order = condition_order(study, p.number)
    runs = [drive_run(p, d, hashes) for d in drives]
    summaries = [_summary(batch, r.key) for r in runs]
    z = [
        responses.drive_latent(
            study, p.number, d.number, d.condition.mode, s.get("peak_decel_mps2"), int(s.get("interventions") or 0), d.condition.layers
        )
        for d, s in zip(drives, summaries, strict=True)
    ]
    block_z = {
        b: sum(zi for d, zi in zip(drives, z, strict=True) if d.block == b) / sum(d.block == b for d in drives)
        for b in {d.block for d in drives}
    }
    rows, t_s = [], 0.0
    for d, r, s, zi in zip(drives, runs, summaries, z, strict=True):
        row = _drive_row(p, d, group, r, s, t_s)
        rows.append(row)
        dataset.clear_drive(layout, p.code, d.number)
        if row["status"] != "done":
            continue
        cols = {"scenario": d.scenario, "mode": d.condition.mode, "seed": d.seed, "condition": d.condition.label, "block": d.block}
        dataset.write_drive_run(layout, p.code, d.number, batch.files(r.key), cols, batch.session_path(r.key))
        answers = responses.drive_answers(study, d.questionnaires, p.number, d.number, zi, block_z[d.block], d.condition)
        extra = {"block": d.block, "condition": d.condition.label, "synthetic": True}
        dataset.write_responses(layout, p.code, d.number, [{**a, **extra} for a in answers], study.file_sha256)
        t_s = row["session_end_s"] + SECONDS_PER_ITEM * len(answers) + d.pause_after_s
    dataset.write_drives(layout, p.code, rows, study.file_sha256)
    # the session's own stages: before the first drive at the participant's own level, after the
    # last at the mean of the drives'
    stage_g = {"before": responses.participant_offset(study, p.number), "after": sum(z) / len(z) if z else 0.0}
    for stage, names in (("before", study.session.before), ("after", study.session.after)):
        stage_rows = []
        for name in names:
            q = study.questionnaire(name)
            tag = 100_001 if stage == "before" else 100_002  # apart from the drive numbers 0, 1, ...
            zq = responses.construct_latent(study, p.number, tag, q.construct, stage_g[stage], None)
            stage_rows += [{**a, "synthetic": True} for a in responses.answers(study, q, p.number, tag, zq)]
        dataset.write_stage_responses(layout, p.code, stage, stage_rows, study.file_sha256)
    order_text = ",".join(study.conditions[i].label for i in order)
    row = {
        "order_group": group,
        "order": order_text,
        "style": p.style,
        "synthetic": True,
        "study": study.name,
        "study_sha256": study.file_sha256,
        "consent": None,
        "status": "complete",
        "status_reason": None,
        "analysed": True,
    }
    dataset.write_participant(layout, p.code, row, study.file_sha256)


def simulate(study: Study, participants: int, out: Path, run: Runner) -> int:
    """Run the protocol for ``participants`` virtual participants into ``out``; the engine's exit code."""
    layout = dataset.StudyLayout(out.resolve())
    dataset.keep_protocol(layout, study.file, study.file_sha256, [q.file for q in study.questionnaires], study.session.consent_file)
    people = cohort(study, participants)
    schedules, runs = plan(study, people)
    print(
        f"study {study.name}: {len(people)} virtual participants, {sum(map(len, schedules.values()))} drives, {len(runs)} distinct runs",
        flush=True,
    )
    code = run(runs, layout.batch)
    hashes = {r.scenario: r.scenario_sha256 for r in runs}
    for p in people:
        assemble_participant(study, layout, p, schedules[p.code], hashes)
    print(
        f"study dataset: {layout.root}/ (participants/, drives/, responses/, summary/, ego/, vehicles/, events/; synthetic answers)",
        flush=True,
    )
    return code
