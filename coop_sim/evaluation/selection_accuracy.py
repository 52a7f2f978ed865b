"""Gaze selection accuracy: Eq. (1)-(2) (e_v = sin alpha) against the plain distance to the ray.

Synthetic scenes seen from the default display's eye point: a target vehicle at distance r on a
lane next to the ego, the vehicle it follows 15-30 m ahead in the same lane (the car-and-truck case,
under 1 degree apart at long range), and 4 more vehicles at random on the three lanes, 10-220 m
ahead. The driver fixates the target; each of the 18 samples of the 0.3 s window (60 Hz) has
Gaussian angular noise of the given standard deviation. Correct: the target is selected.
Four selections: the default, Eq. (2) as written (the argmin of e_v for the sample of the press:
the last of the window); the argmin of e_v averaged over the window; ``guarded``, e_v averaged with
the acceptance bound and runner-up margin (:meth:`coop_sim.human.selection.SelectionConfig.guarded`:
it may refuse, ambiguous / nothing near); and the plain distance to the ray, averaged.

    python -m coop_sim.evaluation.selection_accuracy [--trials 400] [--out docs/GAZE_SELECTION.md]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from coop_sim.evaluation.tables import update_markdown_block
from coop_sim.human.display import Display
from coop_sim.human.selection import Candidate, SelectionConfig, select

NOISES_DEG = (0.5, 1.0, 2.0)
DISTANCES_M = (20.0, 50.0, 100.0, 150.0, 200.0)
LANE_W = 3.5
#: Eq. (2) as written (one sample) and the argmin averaged over the window
PLAIN = SelectionConfig()
AVERAGED = SelectionConfig(window_s=0.3)


def trial(rng: np.random.Generator, r: float, noise_deg: float, cfg: SelectionConfig) -> tuple[str, str, str, str]:
    eye = np.asarray(Display().eye)
    target_lane = int(rng.choice([-1, 1]))
    target = Candidate(vehicle_id="target", x_m=r, y_m=target_lane * LANE_W, z_m=0.75, lane=target_lane)
    cands = [target, Candidate(vehicle_id="leader", x_m=r + rng.uniform(15, 30), y_m=target_lane * LANE_W, z_m=1.8, lane=target_lane)]
    for k in range(4):
        cands.append(Candidate(vehicle_id=f"other{k}", x_m=rng.uniform(10, 220), y_m=int(rng.integers(-1, 2)) * LANE_W, z_m=0.75, lane=0))
    aim = np.array([target.x_m, target.y_m, target.z_m]) - eye
    aim /= np.linalg.norm(aim)
    rays = []
    for _ in range(18):
        d = aim + rng.normal(0.0, math.radians(noise_deg), 3)
        rays.append((eye, d / np.linalg.norm(d)))
    a = select(rays, cands, cfg, metric="e_v")
    b = select(rays, cands, cfg, metric="distance")
    c = select(rays, cands, AVERAGED, metric="e_v")
    d = select(rays[-1:], cands, PLAIN, metric="e_v")
    return (a.vehicle_id or a.reason), (b.vehicle_id or b.reason), (c.vehicle_id or c.reason), (d.vehicle_id or d.reason)


def evaluate(trials: int, seed: int = 0) -> dict[tuple[float, float], dict[str, float]]:
    cfg = SelectionConfig.guarded()
    rng = np.random.default_rng(seed)
    out = {}
    for noise in NOISES_DEG:
        for r in DISTANCES_M:
            res = [trial(rng, r, noise, cfg) for _ in range(trials)]
            ev = [x[0] for x in res]
            dist = [x[1] for x in res]
            plain = [x[2] for x in res]
            single = [x[3] for x in res]
            out[(noise, r)] = {
                "e_v correct": sum(x == "target" for x in ev) / trials,
                "e_v wrong": sum(x not in ("target", "ambiguous", "nothing near the gaze") for x in ev) / trials,
                "e_v refused": sum(x in ("ambiguous", "nothing near the gaze") for x in ev) / trials,
                "distance correct": sum(y == "target" for y in dist) / trials,
                "e_v argmin correct": sum(z == "target" for z in plain) / trials,
                "e_v one sample correct": sum(z == "target" for z in single) / trials,
            }
    return out


def report(results: dict[tuple[float, float], dict[str, float]], trials: int) -> str:
    lines = [
        f"{trials} trials per cell, correct selections. Eq. 2: the argmin of e_v for the sample of the press (the default); "
        "averaged: the argmin of e_v averaged over 0.3 s; guarded: averaged with bound and margin, correct / wrong / refused "
        "(ambiguous or nothing near); dist: the plain distance to the ray, averaged.",
        "",
        "| noise (deg) | " + " | ".join(f"{r:.0f} m" for r in DISTANCES_M) + " |",
        "| --- | " + " | ".join("---" for _ in DISTANCES_M) + " |",
    ]
    for noise in NOISES_DEG:
        cells = []
        for r in DISTANCES_M:
            c = results[(noise, r)]
            cells.append(
                f"Eq. 2 {c['e_v one sample correct']:.0%}; averaged {c['e_v argmin correct']:.0%}; "
                f"guarded {c['e_v correct']:.0%} / {c['e_v wrong']:.0%} / {c['e_v refused']:.0%}; dist {c['distance correct']:.0%}"
            )
        lines.append(f"| {noise:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    text = report(evaluate(args.trials), args.trials)
    print(text)
    if args.out:
        update_markdown_block(args.out, "eval_selection", text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
