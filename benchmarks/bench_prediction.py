"""Prediction time per controller tick with about 50 tracked vehicles, beside one SUMO step.

Records the bg_traffic scene (real SUMO), then times, in this one run, the SUMO steps of the scene
and the tracker and the predictor on the same ticks. Prints medians in milliseconds and the ratio
of the prediction to one SUMO step (target: prediction median under 1 ms).

    python benchmarks/bench_prediction.py
"""

from __future__ import annotations

import statistics
import time

from coop_sim.perception.tracker import Tracker, sense
from coop_sim.prediction.predictor import Predictor
from coop_sim.scenario import loader as scenario
from coop_sim.sim.sumo import SumoBackend
from coop_sim.sim.traffic import spawn


def main() -> None:
    sc = scenario.load("bg_traffic", overrides=["sensor.front_range_m=300", "sensor.rear_range_m=300"])
    step_ms, track_ms, predict_ms, n_tracks = [], [], [], []
    with SumoBackend() as backend:
        corridor = backend.start(sc.network, step_length_s=sc.step_length_s, seed=sc.seed, world_range_m=sc.world_range_m)
        background = spawn(sc, corridor, backend)
        tracker = Tracker(sc.controller_period_s, sc.sensor, corridor.lane_of_d)
        predictor = Predictor(corridor, sc.prediction)
        for _ in range(sc.steps):
            t0 = time.perf_counter()
            snap = backend.step()
            t1 = time.perf_counter()
            background.inflow()
            if snap.ego is None:
                break
            tracks = tracker.step(sense(snap, sc.sensor))
            t2 = time.perf_counter()
            predictor.predict(snap.t_s, snap.ego, tracks)
            t3 = time.perf_counter()
            step_ms.append((t1 - t0) * 1e3)
            track_ms.append((t2 - t1) * 1e3)
            predict_ms.append((t3 - t2) * 1e3)
            n_tracks.append(sum(t.confirmed for t in tracks))
    s, tr, pr = (statistics.median(x) for x in (step_ms, track_ms, predict_ms))
    print(f"{len(step_ms)} ticks, median {statistics.median(n_tracks):.0f} confirmed tracks (range {min(n_tracks[30:])}-{max(n_tracks)})")
    print(f"SUMO step (with the ego's context subscription): median {s:.3f} ms")
    print(f"sensor + tracker                               : median {tr:.3f} ms  ({tr / s:.2f}x a SUMO step)")
    print(
        f"prediction (3 ego alternatives, compositions)  : median {pr:.3f} ms  ({pr / s:.2f}x a SUMO step), p95 {sorted(predict_ms)[int(0.95 * len(predict_ms))]:.3f} ms  (target: median < 1 ms)"
    )


if __name__ == "__main__":
    main()
