"""TOML text parsed into tables, every way it can fail as one :class:`TomlError` (a ValueError):
not UTF-8, not TOML, or nested deeper than the parser can go (``a = [[[[...`` raised a bare
RecursionError, which named no file). The readers of scenario, sweep, study, display, mapping and
listing files catch it and name their file."""

from __future__ import annotations

import tomllib
from typing import Any


class TomlError(ValueError):
    """Text that is not a TOML document; the message says why (and where, for a syntax error)."""


def parse(data: bytes | str) -> dict[str, Any]:
    """The tables of a TOML document (``bytes``: UTF-8)."""
    try:
        return tomllib.loads(data.decode("utf-8") if isinstance(data, bytes) else data)
    except UnicodeDecodeError as exc:
        raise TomlError(f"not UTF-8 text ({exc}); save it as UTF-8") from None
    except RecursionError:
        raise TomlError("arrays or tables nested too deep to read; nest them less") from None
    except tomllib.TOMLDecodeError as exc:
        raise TomlError(str(exc)) from None
