"""Files written whole or not at all: every file coop-sim writes goes through here.

A file is written under a hidden temporary name beside it (``.NAME.<pid>-<hex>.tmp``: skipped by
pyarrow datasets as hidden, by ``*.parquet`` globs, and unique to its writer, so two processes never
share one) and renamed onto its name only once complete. On any error, a full disk (ENOSPC) as
much as an exception of the writer or Ctrl-C, the temporary file is removed: a reader sees the old
file or the new one, and a failed write leaves nothing behind that would fill the disk.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any


def temporary_name(path: Path, suffix: str = "") -> Path:
    """The hidden temporary name ``path`` is written under (``suffix`` after ``.tmp``, e.g. ``.mp4``
    for a writer that picks its format by the name)."""
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(3)}.tmp{suffix}")


@contextlib.contextmanager
def replacing(path: Path, suffix: str = "") -> Iterator[Path]:
    """A temporary path to write ``path``'s new content to; renamed onto ``path`` when the block
    ends normally, removed when it raises."""
    tmp = temporary_name(Path(path), suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def open_replacing(path: Path, mode: str = "w", **kwargs: Any) -> Iterator[IO[Any]]:
    """``open(path, mode)`` for writing, atomically (:func:`replacing`); text is UTF-8 unless given."""
    if "b" not in mode:
        kwargs.setdefault("encoding", "utf-8")
    with replacing(path) as tmp, open(tmp, mode, **kwargs) as f:
        yield f


def write_text(path: Path, text: str) -> None:
    """``path.write_text(text)`` (UTF-8), atomically."""
    with open_replacing(path, "w") as f:
        f.write(text)


def write_bytes(path: Path, data: bytes) -> None:
    """``path.write_bytes(data)``, atomically."""
    with open_replacing(path, "wb") as f:
        f.write(data)


def copy(src: Path, dst: Path) -> None:
    """``shutil.copyfile(src, dst)``, atomically."""
    import shutil

    with replacing(dst) as tmp:
        shutil.copyfile(src, tmp)
