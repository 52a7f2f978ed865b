"""``coop-sim sweep FILE``: a sweep file (TOML) expanded into the runs of a batch dataset.

A sweep names scenarios, modes, seeds and parameter axes over any dotted scenario path (``--set``
paths: ``driver.delay_s``, ``sensor.position_noise_m``, ``ego.speed_mps``, ...)::

    name = "intervention_timing"
    scenarios = ["s2_sports_car", "s3_ramp_merge"]
    modes = ["cooperative"]
    seeds = 3                        # seeds 0..2 (0 is the nominal scenario), or a list [0, 4, 7]
    baseline_modes = ["automated"]   # each scenario and seed once more, without the axes (the reference)
    design = "grid"                  # every combination of the axes' values; "lhs": a Latin hypercube (scipy.stats.qmc)
    [planner]                        # the planner of every run (default: the scenario's; coop-sim list planners)
    name = "longitudinal"            # and any of its parameters, e.g. least_risk.decel_mps2 = 8.0
    [set]                            # overrides of every run (e.g. duration_s = 12.0)
    [axes]
    "driver.delay_s" = [0.0, 1.0, 2.0]          # grid: the values
    # "sensor.position_noise_m" = { low = 0.0, high = 1.0 }   # lhs: the range (samples = N, sample_seed = 0)
    # "ego.speed_mps+ego.desired_speed_mps" = [26.0, 30.0]    # paths joined by "+": one axis, the same value in each
    # "planner.name" = ["longitudinal", "joint"]              # the planners compared, point by point

Each point of the design is a variant of each scenario: its runs go into the batch layout as
scenario ``<scenario>~<sweep>~p<point>`` (the baseline: ``<scenario>~<sweep>~base``; the sweep's
name keeps two sweeps of one scenario in one dataset apart), so the dataset, the resume
and the engines (``--engine local|ray``) are the batch's. Their summaries carry ``sweep`` (its
name), ``sweep_scenario`` (the scenario), ``sweep_point`` (-1 for the baseline), ``sweep_axes``
(the paths, comma-separated) and one ``param_*`` column per axis with the value the run used, null
where the parameter does not apply to the run (``driver.*`` outside cooperative mode). A run
is done if its summary says so and has the same axis values: change an axis and those points run again.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from scipy.stats import qmc

from coop_sim import toml_text
from coop_sim.apps.pool import Pool
from coop_sim.apps.runner import Outputs, RunSpec, param_applies, refuse_planner_without_planning
from coop_sim.contracts.columns import MAX_SEED, MODES, PARAM_PREFIX
from coop_sim.contracts.errors import ScenarioError
from coop_sim.results.run_files import param_column
from coop_sim.scenario import loader

DESIGNS = ("grid", "lhs")
_KEYS = {"name", "scenarios", "modes", "seeds", "baseline_modes", "design", "samples", "sample_seed", "planner", "set", "axes"}


@dataclass(frozen=True, slots=True)
class Sweep:
    name: str
    scenarios: tuple[str, ...]
    modes: tuple[str, ...]
    seeds: tuple[int, ...]
    baseline_modes: tuple[str, ...]
    fixed: tuple[str, ...]  # --set overrides of every run
    axes: tuple[str, ...]
    points: tuple[tuple[Any, ...], ...]  # one value per axis


def _toml_value(v: Any, where: str) -> str:
    """A value as TOML text (an override's right-hand side), written by tomli-w."""
    text = tomli_w.dumps({"v": v})
    if not text.startswith("v = "):  # a table: tomli-w writes it as a [v] section
        raise ScenarioError(f"{where}: a table is not an axis value; give each of its fields as an axis of its own (path.field)")
    return text.removeprefix("v = ").rstrip("\n")


def latin_hypercube(ranges: list[tuple[float, float]], samples: int, seed: int) -> list[tuple[float, ...]]:
    """``samples`` points: each axis's range cut into ``samples`` equal strata, one point in each
    (scipy's :class:`~scipy.stats.qmc.LatinHypercube`, seeded)."""
    unit = qmc.LatinHypercube(d=len(ranges), rng=np.random.default_rng(seed)).random(samples)
    low = np.array([lo for lo, _ in ranges])
    span = np.array([hi - lo for lo, hi in ranges])
    return [tuple(round(float(x), 9) for x in low + row * span) for row in unit]


def load_sweep(path: Path) -> Sweep:
    """Read and check a sweep file (every error names the file and the key)."""
    try:
        raw = toml_text.parse(path.read_bytes())
    except (OSError, toml_text.TomlError) as exc:
        raise ScenarioError(f"{path}: not a readable TOML sweep file ({exc})") from None
    unknown = set(raw) - _KEYS
    if unknown:
        raise ScenarioError(f"{path}: unknown keys {sorted(unknown)}; a sweep file has {sorted(_KEYS)}")
    name = str(raw.get("name") or path.stem)
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", name):
        raise ScenarioError(
            f'{path}: name = {name!r} is not a sweep name; give letters, digits, _ and - only (it names the runs\' partitions), e.g. "timing"'
        )
    scenarios = raw.get("scenarios")
    if not isinstance(scenarios, list) or not scenarios or not all(isinstance(s, str) for s in scenarios):
        raise ScenarioError(f"{path}: scenarios = [...] names at least one scenario")
    modes = tuple(raw.get("modes", ["cooperative"]))
    baseline = tuple(raw.get("baseline_modes", []))
    for m in (*modes, *baseline):
        if m not in MODES:
            raise ScenarioError(f"{path}: unknown mode {m!r}; use any of {', '.join(MODES)}")
    seeds_raw = raw.get("seeds", 1)
    if isinstance(seeds_raw, int) and not isinstance(seeds_raw, bool) and seeds_raw >= 1:
        seeds = tuple(range(seeds_raw))
    elif isinstance(seeds_raw, list) and seeds_raw and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds_raw):
        seeds = tuple(seeds_raw)
    else:
        raise ScenarioError(f"{path}: seeds = N (seeds 0..N-1, N >= 1) or a list of seeds >= 0, not {seeds_raw!r}")
    if max(seeds) > MAX_SEED:
        raise ScenarioError(f"{path}: seeds go up to {max(seeds)}, beyond SUMO's seeds (a 32-bit integer); keep them within 0..{MAX_SEED}")
    planner = raw.get("planner", {})
    if not isinstance(planner, dict):
        raise ScenarioError(f'{path}: [planner] is a table: name = "..." and the planner\'s parameters (coop-sim list planners)')
    fixed = tuple(
        f"{k}={_toml_value(v, f'{path}: {k}')}" for k, v in (*_flatten(planner, path, "planner."), *_flatten(raw.get("set", {}), path))
    )
    refuse_planner_without_planning((*modes, *baseline), fixed)
    axes_raw = raw.get("axes", {})
    if not isinstance(axes_raw, dict) or not axes_raw:
        raise ScenarioError(f'{path}: [axes] names at least one dotted scenario path, e.g. "driver.delay_s" = [0.0, 2.0]')
    axes = tuple(axes_raw)
    design = raw.get("design", "grid")
    if design == "grid":
        values = []
        for a in axes:
            v = axes_raw[a]
            if not isinstance(v, list) or not v:
                raise ScenarioError(f"{path}: axes.{a}: a grid axis is a list of values, e.g. [0.0, 1.0, 2.0]")
            values.append(v)
        points = tuple(itertools.product(*values))
    elif design == "lhs":
        samples = raw.get("samples")
        if not isinstance(samples, int) or samples < 1:
            raise ScenarioError(f'{path}: design = "lhs" needs samples = N (N >= 1)')
        ranges = []
        for a in axes:
            v = axes_raw[a]
            if not isinstance(v, dict) or set(v) != {"low", "high"} or not float(v["low"]) <= float(v["high"]):
                raise ScenarioError(f"{path}: axes.{a}: an lhs axis is {{ low = L, high = H }} with L <= H")
            ranges.append((float(v["low"]), float(v["high"])))
        points = tuple(latin_hypercube(ranges, samples, int(raw.get("sample_seed", 0))))
    else:
        raise ScenarioError(f"{path}: design {design!r}: use one of {', '.join(DESIGNS)}")
    return Sweep(name, tuple(scenarios), modes, seeds, baseline, fixed, axes, points)


def _flatten(table: Any, path: Path, prefix: str = "") -> list[tuple[str, Any]]:
    if not isinstance(table, dict):
        raise ScenarioError(f"{path}: [set] is a table of scenario values")
    out = []
    for k, v in table.items():
        if isinstance(v, dict):
            out += _flatten(v, path, f"{prefix}{k}.")
        else:
            out.append((f"{prefix}{k}", v))
    return out


def _column_value(v: Any, where: str) -> Any:
    """A point's value as its ``param_*`` column: numbers as floats, strings as they are, the rest as TOML text."""
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    return v if isinstance(v, str) else _toml_value(v, where)


def _columns_for(mode: str, cols: tuple[tuple[str, Any], ...]) -> tuple[tuple[str, Any], ...]:
    """A point's columns for a run in ``mode``: null where the parameter does not apply to it."""
    return tuple((c, v if not c.startswith(PARAM_PREFIX) or param_applies(c, mode) else None) for c, v in cols)


def sweep_specs(sweep: Sweep, out: Path) -> list[RunSpec]:
    """Every run of the sweep into the batch at ``out``: scenarios x points x modes x seeds, and the
    baselines. Each point is loaded once (seed 0) here, so a bad path or value fails before any run starts."""
    root = out.resolve()
    width = len(str(max(len(sweep.points) - 1, 0)))
    axes_text = ",".join(sweep.axes)
    specs: list[RunSpec] = []
    seen: set[str] = set()
    for source in sweep.scenarios:
        sc = loader.load(source, overrides=list(sweep.fixed))
        if sc.name in seen:
            raise ScenarioError(f"sweep {sweep.name}: scenario {sc.name!r} is given twice")
        seen.add(sc.name)
        base = {"sweep": sweep.name, "sweep_scenario": sc.name, "sweep_axes": axes_text}
        for m in sweep.baseline_modes:
            outputs = Outputs(
                batch=root,
                name=f"{sc.name}~{sweep.name}~base",
                columns=(*base.items(), ("sweep_point", -1)),
                scenario_sha256=sc.file_sha256,
            )
            specs += [RunSpec(source, m, s, sweep.fixed, outputs) for s in sweep.seeds]
        for i, point in enumerate(sweep.points):
            pairs = [(path, v) for a, v in zip(sweep.axes, point, strict=True) for path in a.split("+")]  # a+b: both paths, one value
            where = f"sweep {sweep.name}, point {i}"
            overrides = (*sweep.fixed, *(f"{path}={_toml_value(v, where)}" for path, v in pairs))
            try:
                loader.load(source, seed=0, overrides=list(overrides))
            except ScenarioError as exc:
                raise ScenarioError(f"sweep {sweep.name}, point {i} ({', '.join(overrides)}): {exc}") from exc
            cols = (
                *base.items(),
                ("sweep_point", i),
                *((param_column(path), _column_value(v, where)) for path, v in pairs),
            )
            name = f"{sc.name}~{sweep.name}~p{i:0{width}d}"
            for m in sweep.modes:
                outputs = Outputs(batch=root, name=name, columns=_columns_for(m, cols), scenario_sha256=sc.file_sha256)
                specs += [RunSpec(source, m, s, overrides, outputs) for s in sweep.seeds]
    return specs


#: A sweep's run partition as coop-sim named it before runs carried their sweep's name (``S~p03``, ``S~base``).
_OLD_PARTITION = re.compile(r"scenario=[^~]+~(p\d+|base)")


def refuse_old_partitions(out: Path) -> None:
    """A dataset with sweep runs named the old way (without the sweep's name) is refused: a sweep
    resumed into it would add its runs beside the old ones under the same ``sweep``, counted twice."""
    old = sorted(p.name for p in (out / "summary").glob("scenario=*") if _OLD_PARTITION.fullmatch(p.name))
    if old:
        raise ScenarioError(
            f"{out} holds sweep runs named the old way, without their sweep's name ({', '.join(old[:3])}{', ...' if len(old) > 3 else ''}): "
            "a sweep into it would count them beside its own; give another --out, or move that dataset away first"
        )


def run_sweep(
    path: Path, out: Path, jobs: int, *, engine: str = "local", address: str | None = None, force: bool = False, pool: Pool | None = None
) -> int:
    from coop_sim.apps.batch import run_specs

    sweep = load_sweep(path)
    refuse_old_partitions(out)
    todo = sweep_specs(sweep, out)
    print(
        f"sweep {sweep.name}: {len(sweep.points)} points x {len(sweep.scenarios)} scenarios x {len(sweep.modes)} modes x "
        f"{len(sweep.seeds)} seeds, {len(todo)} runs (baselines included)",
        flush=True,
    )
    return run_specs(todo, out, jobs, force, engine=engine, address=address, what=f"sweep {sweep.name}", pool=pool)
