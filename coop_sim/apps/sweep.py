"""``coop-sim sweep``: the intervention-timing experiment, cooperative runs with the press moved
earlier and later, and the benefit (automated minus cooperative peak braking) against the press time."""

from __future__ import annotations

from pathlib import Path

from coop_sim.cosim.runs import run_mode, sumo_backend
from coop_sim.cosim.sessions import generate_session
from coop_sim.human.sources import ReplaySource
from coop_sim.results import parquet_io
from coop_sim.scenario import loader


def run_sweep(scenarios: list[str], leads_s: list[float], seeds: int, out: Path) -> Path:
    rows = []
    for name in scenarios:
        for seed in range(seeds):
            auto = run_mode(loader.load(name, seed=seed), "automated")
            for lead in leads_s:
                sc = loader.load(name, seed=seed, overrides=[f"driver.press_before_cut_in_s={lead}"])
                coop = run_mode(sc, "cooperative", source=ReplaySource(generate_session(sc, sumo_backend())))
                benefit = auto.summary["peak_decel_mps2"] - coop.summary["peak_decel_mps2"]
                rows.append({"scenario": name, "seed": seed, "press_minus_cut_in_s": -lead, "peak_decel_automated_mps2": auto.summary["peak_decel_mps2"],
                             "peak_decel_cooperative_mps2": coop.summary["peak_decel_mps2"], "benefit_mps2": benefit})  # fmt: skip
                print(
                    f"{name} seed {seed}: press {lead:g} s before the cut-in -> peak decel {coop.summary['peak_decel_mps2']:.2f} m/s^2 (saves {benefit:.2f})",
                    flush=True,
                )
    path = out / "sweep.parquet"
    parquet_io.write_rows(path, rows, {"scenario": "str", "seed": "int"}, {"coop_sim.sweep": "press time vs benefit"})
    return path
