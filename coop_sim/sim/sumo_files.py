"""SUMO's own files: reading them with sumolib (the only module that imports it), and the options
that make SUMO write its standard outputs.

- vehicle types (``sumo_nets/vtypes.add.xml``): :func:`vtype_dimensions`;
- SUMO's outputs of a run (``--sumo-output fcd,ssm,lanechange``): :func:`output_options` gives the
  command-line options, the SSM device on every vehicle; :func:`ssm_min_ttc` reads the SSM file
  (:mod:`coop_sim.results.sumo_ssm` its per-step trajectories);
  :func:`coop_sim.results.run_files.move_sumo_outputs` puts them in the run's folder. SUMO's
  lane-change output lacks the ego wherever coop-sim moves it (``moveToXY``: SUMO's lane-change
  model never runs for it): :class:`EgoLaneChanges` writes the ego's changes in SUMO's format
  beside it (:data:`EGO_LANECHANGE_FILE`);
- a network's lanes for the ``.sumocfg`` export (:func:`read_net`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from coop_sim import atomic
from coop_sim.world.types import EGO_ID

#: SUMO's standard outputs a run can write, and each one's file name in the run's ``sumo/`` folder.
SUMO_OUTPUTS: dict[str, str] = {"fcd": "fcd.xml", "ssm": "ssm.xml", "lanechange": "lanechange.xml"}
#: coop-sim's file beside SUMO's lane-change output: the ego's lane changes in SUMO's format.
EGO_LANECHANGE_FILE = "ego_lanechange.xml"

#: The SSM device's measures and thresholds: a conflict is logged while a measure passes its
#: threshold. SUMO's defaults (TTC < 3 s, DRAC > 3 m/s^2, PET < 2 s) would log only the close calls;
#: these log every encounter, so that a run's SSM output can be set beside our measures step by
#: step (coop_sim.results.sumo_ssm, docs/SAFETY_METRICS.md). No encounter type is excluded
#: (``--device.ssm.exclude-conflict-types`` empty: SUMO's default, said here so it stays so).
SSM_MEASURES = ("TTC", "DRAC", "PET")
SSM_THRESHOLDS = (1e9, 0.0, 1e9)


def _sumolib() -> Any:
    # imported where a file is read, not with this module: the batch command checks --sumo-output
    # before it starts its workers and needs no sumolib for that (benchmarks/bench_startup.py)
    import sumolib

    return sumolib


def parse_outputs(text: str) -> tuple[str, ...]:
    """``fcd,ssm`` -> ("fcd", "ssm"); an unknown name raises ValueError naming the choices."""
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    bad = [n for n in names if n not in SUMO_OUTPUTS]
    if bad or not names:
        raise ValueError(f"--sumo-output {text!r}: unknown output {', '.join(bad) or '(none)'}; use any of {','.join(SUMO_OUTPUTS)}")
    return names


def output_options(outputs: Mapping[str, Path], *, ssm_range_m: float = 100.0) -> list[str]:
    """SUMO command-line options writing ``{output name: file}``; ``ssm_range_m``: the SSM
    device's range (m; the run's world range)."""
    opts: list[str] = []
    for name, path in outputs.items():
        if name == "fcd":
            opts += ["--fcd-output", str(path), "--fcd-output.acceleration", "true"]
        elif name == "lanechange":
            opts += ["--lanechange-output", str(path)]
        elif name == "ssm":
            opts += [
                # every vehicle carries the device, not the ego alone: a device logs only the encounters
                # its own vehicle can classify from its lane and route, so a vehicle that follows the
                # ego (a cut-in that ends behind it, the ego merging in front of it) is in that vehicle's
                # device only, with the ego as its foe; the range is the run's world range, in which
                # coop-sim sees the others (SUMO's default, 50 m, misses a closing leader further ahead)
                "--device.ssm.probability", "1",
                "--device.ssm.file", str(path),
                "--device.ssm.measures", " ".join(SSM_MEASURES),
                "--device.ssm.thresholds", " ".join(f"{t:g}" for t in SSM_THRESHOLDS),
                "--device.ssm.range", f"{ssm_range_m:g}",
                "--device.ssm.exclude-conflict-types", "",
                "--device.ssm.trajectories", "true",
            ]  # fmt: skip
        else:
            raise ValueError(f"unknown SUMO output {name!r}; use any of {', '.join(SUMO_OUTPUTS)}")
    return opts


@dataclass(frozen=True, slots=True, kw_only=True)
class LaneChange:
    """One lane change as SUMO's lane-change output has it: ``time_s`` the start of the step in
    which the vehicle's lane became ``to_lane`` (SUMO's stamp), lanes as SUMO lane ids, ``direction``
    +1 left / -1 right, ``pos_m`` the front bumper's position on the new lane."""

    time_s: float
    from_lane: str
    to_lane: str
    direction: int
    speed_mps: float
    pos_m: float


class EgoLaneChanges:
    """The ego's lane changes while coop-sim moves it, written in SUMO's lane-change output format
    (SUMO's own file has them only where SUMO drives the ego: ``reactive`` mode)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.changes: list[LaneChange] = []
        self.moved_by_coop_sim = False

    def add(self, change: LaneChange) -> None:
        self.changes.append(change)

    def write(self) -> None:
        if self.moved_by_coop_sim:
            what = (
                f"the lane changes of the ego ({EGO_ID}), which coop-sim moves (moveToXY), so SUMO's lane-change output beside this "
                "file lacks them; time: the start of the step in which SUMO put the ego on the new lane (as SUMO stamps its own); "
                'reason "coop-sim" (its planner); no gap attributes (SUMO\'s lane-change model computes those, and it did not run)'
            )
        else:
            what = f"none: SUMO drove the ego ({EGO_ID}) in this run, so its lane changes are in SUMO's lane-change output beside this file"
        lines = ['<?xml version="1.0" encoding="UTF-8"?>', f"<!-- written by coop-sim in SUMO's lane-change output format: {what} -->"]
        lines.append("<lanechanges>")
        for c in self.changes:
            attrs = {"id": EGO_ID, "type": EGO_ID, "time": f"{c.time_s:.2f}", "from": c.from_lane, "to": c.to_lane, "dir": str(c.direction),
                     "speed": f"{c.speed_mps:.2f}", "pos": f"{c.pos_m:.2f}", "reason": "coop-sim"}  # fmt: skip
            lines.append("    <change " + " ".join(f"{k}={quoteattr(v)}" for k, v in attrs.items()) + "/>")
        lines.append("</lanechanges>")
        atomic.write_text(self.path, "\n".join(lines) + "\n")


def vtype_dimensions(vtypes_file: Path) -> dict[str, tuple[float, float]]:
    """(length, width) in metres of every ``<vType>`` of an additional file."""
    return {str(t.id): (float(t.length), float(t.width)) for t in _sumolib().xml.parse(str(vtypes_file), "vType")}


def ssm_conflicts(ssm_file: Path) -> list[dict[str, Any]]:
    """The conflicts of an SSM output: ego, foe, begin/end time and the minimum TTC (s, with its time)."""
    out = []
    for c in _sumolib().xml.parse(str(ssm_file), "conflict"):
        row: dict[str, Any] = {"ego": c.ego, "foe": c.foe, "begin_s": float(c.begin), "end_s": float(c.end)}
        for m in c.getChild("minTTC") if c.hasChild("minTTC") else []:
            value = float(m.value) if m.value not in (None, "NA") else math.inf
            row |= {"min_ttc_s": value, "min_ttc_t_s": float(m.time) if m.time not in (None, "NA") else math.nan}
        out.append(row)
    return out


def ssm_min_ttc(ssm_file: Path, vehicle_id: str = EGO_ID) -> float:
    """The smallest TTC SUMO's SSM device logged for ``vehicle_id`` as the ego of a conflict (inf if none)."""
    values = [c.get("min_ttc_s", math.inf) for c in ssm_conflicts(ssm_file) if c["ego"] == vehicle_id]
    return min(values, default=math.inf)


def ssm_ttc_series(ssm_file: Path, vehicle_id: str = EGO_ID) -> list[tuple[float, float, str]]:
    """(time, TTC, foe) of every step SUMO's SSM device computed a TTC for ``vehicle_id`` (the
    trajectories of its conflicts)."""
    out: list[tuple[float, float, str]] = []
    for c in _sumolib().xml.parse(str(ssm_file), "conflict"):
        if c.ego != vehicle_id or not c.hasChild("TTCSpan"):
            continue
        times = _floats(c.getChild("timeSpan")[0].values)
        ttcs = _floats(c.getChild("TTCSpan")[0].values)
        out += [(t, v, str(c.foe)) for t, v in zip(times, ttcs, strict=False) if math.isfinite(v)]
    return sorted(out)


def _floats(text: str) -> list[float]:
    return [float(x) if x != "NA" else math.nan for x in text.split()]


def read_net(net_file: Path) -> Any:
    """The network as a ``sumolib.net.Net`` (edges, lanes, shapes)."""
    return _sumolib().net.readNet(str(net_file))


def lane_ids(net: Any) -> Iterable[str]:
    return [lane.getID() for edge in net.getEdges() for lane in edge.getLanes()]
