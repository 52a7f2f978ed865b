"""The error tree of coop-sim: every error a user can cause has a message that says what to fix.

The command line turns any :class:`CoopSimError` into one line and exit code 2.
"""

from __future__ import annotations


class CoopSimError(Exception):
    """Base of every error coop-sim raises on purpose (bad input, a refused scenario, a lost peer)."""


class ScenarioError(CoopSimError, ValueError):
    """A scenario file or override is malformed or inconsistent; the message says how to fix it."""


class PlannerError(ScenarioError):
    """A planner name or parameter that is not registered or not valid; the message names the valid ones."""


class BackendError(CoopSimError, RuntimeError):
    """The simulator refused or lost something (a vehicle it cannot insert, a network it cannot load)."""


class MessageError(CoopSimError, ValueError):
    """A wire message that is malformed, out of range or not of our schema (counted and dropped)."""


class SessionError(CoopSimError, ValueError):
    """A recorded gaze session file that cannot be read; the message names the line."""


class RunDirError(CoopSimError):
    """A directory that is not a finished run (replay, report); the message says what to pass."""


class PeerError(CoopSimError, RuntimeError):
    """A process on the other side of the bus did not appear or answer in time."""


class DisplayError(CoopSimError, ValueError):
    """A display set-up (``services/displays.toml`` or another file) that is malformed or not there."""


class ClockError(CoopSimError, ValueError):
    """A device clock that cannot be mapped to the simulation clock (no offset, or beyond the tolerance)."""


class ConfigError(CoopSimError, ValueError):
    """A configuration file (e.g. an LSL mapping) that is malformed; the message says what to fix."""
