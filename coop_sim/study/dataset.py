"""A study's dataset: one hive-partitioned dataset per table below ``OUT``.

``OUT/summary/``, ``ego/``, ``vehicles/``, ``events/``: each drive's run tables as a batch has them
(``participant=P/drive=N/<table>.parquet``), with the drive's ``scenario``, ``mode``, ``seed``,
``condition`` and ``block`` as columns; ``OUT/responses/participant=P/drive=N/responses.parquet``
(one row per item answered after drive N, the raw position and its score); ``OUT/drives/
participant=P/drives.parquet`` (one row per drive: order, condition, scenario, status, timings);
``OUT/participants/participant=P/participants.parquet`` (code, order group, consent, how the
session ended and whether its data are analysed; nothing identifying);
``OUT/stage_responses/participant=P/stage=S/responses.parquet`` (the answers of the session's
stages ``before`` the first drive and ``after`` the last).
``OUT/session/participant=P/drive=N/session.gaze.jsonl`` is the driver's input a drive used (its
gaze, presses and selections: what replay and capture of the drive overlay).
``OUT/protocol/`` holds the study file and its questionnaires as run; a virtual cohort's engine batch is ``OUT/batch/``.
Every table has ``synthetic`` where data may come from a response model or a virtual participant.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coop_sim.contracts.columns import RUN_TABLES
from coop_sim.human.session import SESSION_FILE
from coop_sim.results import parquet_io

DRIVE_KINDS = {
    "drive": "int", "block": "int", "condition": "str", "mode": "str", "layers": "str", "scenario": "str", "seed": "int",
    "repetition": "int", "practice": "bool", "status": "str", "attempts": "int", "run": "str", "error": "str", "order_group": "int",
    "questionnaires": "str", "synthetic": "bool", "started_at": "str",
}  # fmt: skip
RESPONSE_KINDS = {
    "questionnaire": "str", "item": "int", "kind": "str", "position": "int", "value": "float", "text": "str", "block": "int",
    "condition": "str", "synthetic": "bool",
}  # fmt: skip
PARTICIPANT_KINDS = {
    "order_group": "int", "order": "str", "style": "str", "synthetic": "bool", "study": "str", "study_sha256": "str",
    "consent": "str", "status": "str", "status_reason": "str", "analysed": "bool",
}  # fmt: skip
#: The stage is the partition (``stage=before``), as the drive is the responses'.
STAGE_RESPONSE_KINDS = {k: v for k, v in RESPONSE_KINDS.items() if k not in ("block", "condition")}


@dataclass(frozen=True, slots=True)
class StudyLayout:
    """Where a study dataset's files are."""

    root: Path

    def run_path(self, table: str, participant: str, drive: int) -> Path:
        return self.root / table / f"participant={participant}" / f"drive={drive}" / f"{table}.parquet"

    def responses_path(self, participant: str, drive: int) -> Path:
        return self.root / "responses" / f"participant={participant}" / f"drive={drive}" / "responses.parquet"

    def session_path(self, participant: str, drive: int) -> Path:
        return self.root / "session" / f"participant={participant}" / f"drive={drive}" / SESSION_FILE

    def drives_path(self, participant: str) -> Path:
        return self.root / "drives" / f"participant={participant}" / "drives.parquet"

    def participants_path(self, participant: str) -> Path:
        return self.root / "participants" / f"participant={participant}" / "participants.parquet"

    @property
    def study_file(self) -> Path:
        return self.root / "protocol" / "study.toml"

    @property
    def questionnaire_dir(self) -> Path:
        return self.root / "protocol" / "questionnaires"

    @property
    def consent_dir(self) -> Path:
        return self.root / "protocol" / "consent"

    def stage_responses_path(self, participant: str, stage: str) -> Path:
        return self.root / "stage_responses" / f"participant={participant}" / f"stage={stage}" / "responses.parquet"

    @property
    def batch(self) -> Path:
        return self.root / "batch"

    def table(self, name: str) -> Path:
        return self.root / name

    def participants(self) -> list[str]:
        return sorted(p.parent.name.split("=", 1)[1] for p in self.root.glob("participants/participant=*/participants.parquet"))


def keep_protocol(layout: StudyLayout, study_file: str, sha256: str, questionnaire_files: Sequence[str], consent_file: str = "") -> None:
    """The study file, its questionnaires and its consent text as run (``OUT/protocol/``, the
    consent text in ``protocol/consent/``); another study's dataset is refused."""
    import hashlib

    from coop_sim.contracts.errors import ScenarioError

    if layout.study_file.exists():
        if hashlib.sha256(layout.study_file.read_bytes()).hexdigest() != sha256:
            raise ScenarioError(
                f"{layout.root}: holds another study's dataset (its protocol/study.toml is not {study_file}); give another --out"
            )
        return
    files = [(q, layout.questionnaire_dir / Path(q).name) for q in questionnaire_files]
    if consent_file:
        files.append((consent_file, layout.consent_dir / Path(consent_file).name))
    for src, dst in [*files, (study_file, layout.study_file)]:
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_name(f".{dst.name}.tmp")
        shutil.copyfile(src, tmp)
        tmp.replace(dst)  # the study file last: it marks the protocol complete


def _meta(study_sha256: str) -> dict[str, Any]:
    from coop_sim import __version__

    return {"coop_sim.study_sha256": study_sha256, "coop_sim.version": __version__}


def write_participant(layout: StudyLayout, participant: str, row: Mapping[str, Any], study_sha256: str) -> None:
    parquet_io.write_rows(layout.participants_path(participant), [row], PARTICIPANT_KINDS, _meta(study_sha256))


def write_drives(layout: StudyLayout, participant: str, rows: Sequence[Mapping[str, Any]], study_sha256: str) -> None:
    parquet_io.write_rows(layout.drives_path(participant), rows, DRIVE_KINDS, _meta(study_sha256))


def write_responses(layout: StudyLayout, participant: str, drive: int, rows: Sequence[Mapping[str, Any]], study_sha256: str) -> None:
    if rows:
        parquet_io.write_rows(layout.responses_path(participant, drive), rows, RESPONSE_KINDS, _meta(study_sha256))


def write_stage_responses(layout: StudyLayout, participant: str, stage: str, rows: Sequence[Mapping[str, Any]], study_sha256: str) -> None:
    if rows:
        parquet_io.write_rows(layout.stage_responses_path(participant, stage), rows, STAGE_RESPONSE_KINDS, _meta(study_sha256))


def write_drive_run(
    layout: StudyLayout, participant: str, drive: int, files: Mapping[str, Path], columns: Mapping[str, Any], session: Path | None = None
) -> None:
    """A drive's run tables (a finished run's files, e.g. of the engine's batch) into the study
    dataset with the drive's ``columns`` first, and the driver's ``session`` file the run used if it
    has one; all or nothing, the summary last."""
    if session is not None and session.exists():
        dst = layout.session_path(participant, drive)
        dst.parent.mkdir(parents=True, exist_ok=True)
        tmp = dst.with_name(f".{dst.name}.tmp")
        shutil.copyfile(session, tmp)
        tmp.replace(dst)
    order = [t for t in RUN_TABLES if t != "summary"] + ["summary"]
    parquet_io.write_files([(layout.run_path(t, participant, drive), parquet_io.with_columns(files[t], columns)) for t in order])


def clear_drive(layout: StudyLayout, participant: str, drive: int) -> None:
    """Remove a drive's run tables and answers (a drive to be repeated)."""
    for table in (*RUN_TABLES, "responses", "session"):
        d = layout.root / table / f"participant={participant}" / f"drive={drive}"
        if d.is_dir():
            shutil.rmtree(d)


def read(layout: StudyLayout, table: str, columns: Sequence[str] | None = None) -> dict[str, list[Any]]:
    """One table of the dataset as columns (the partition keys included); empty if it has no file yet."""
    root = layout.table(table)
    if not root.is_dir() or not any(root.rglob("*.parquet")):
        return {}
    return parquet_io.read_dataset(root, columns)


def rows(columns: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    keys = list(columns)
    return [dict(zip(keys, values, strict=True)) for values in zip(*(columns[k] for k in keys), strict=True)]
