"""Tracker: the batch filter is filterpy's filter; lifecycles; bad measurements never propagate."""

import math

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_sim.perception.tracker import Measurement, SensorConfig, Tracker, model_matrices, sense, white_noise
from coop_sim.world.types import VehicleState, WorldSnapshot

DT = 0.1


def lane_of_d(d: float) -> int:
    return max(0, min(2, round(d / 3.5)))


def meas(vid: str, s: float, d: float, v: float) -> Measurement:
    return Measurement(vid, s, d, v, "car", 4.5, 1.8)


@settings(max_examples=50, deadline=None)
@given(dim=st.sampled_from([2, 3]), dt=st.floats(1e-3, 2.0), var=st.floats(1e-6, 1e3))
def test_white_noise_is_filterpys_q_discrete_white_noise(dim: int, dt: float, var: float) -> None:
    np.testing.assert_array_equal(white_noise(dim, dt, var), Q_discrete_white_noise(dim=dim, dt=dt, var=var))


def test_white_noise_refuses_a_dimension_it_does_not_model() -> None:
    with pytest.raises(ValueError, match="dim 4"):
        white_noise(4, 0.1, 1.0)


def test_batch_filter_equals_filterpy_kalman_filter() -> None:
    cfg = SensorConfig(position_noise_m=0.3, speed_noise_mps=0.2)
    F, Q, H, R = model_matrices(DT, cfg)
    rng = np.random.default_rng(1)
    tracker = Tracker(DT, cfg, lane_of_d)
    refs: dict[str, KalmanFilter] = {}
    truth = {"a": (100.0, 30.0, 0.0), "b": (150.0, 22.0, 3.5), "c": (60.0, 35.0, 7.0)}
    for k in range(60):
        t = k * DT
        ms = [
            meas(vid, s + v * t + 0.25 * t * t + rng.normal(0, 0.3), d + rng.normal(0, 0.3), v + 0.5 * t + rng.normal(0, 0.2))
            for vid, (s, v, d) in truth.items()
            if not (vid == "b" and 20 <= k < 25)  # a dropout: b's track coasts
        ]
        tracker.step(ms)
        for vid, kf in refs.items():  # filterpy: predict every tick, update when measured
            kf.predict()
            m = next((m for m in ms if m.vehicle_id == vid), None)
            if m is not None:
                kf.update(np.array([m.s_m, m.speed_mps, m.d_m]))
        for m in ms:
            if m.vehicle_id not in refs:
                kf = refs[m.vehicle_id] = KalmanFilter(dim_x=5, dim_z=3)
                kf.F, kf.Q, kf.H, kf.R = F, Q, H, R
                kf.x = np.array([m.s_m, m.speed_mps, 0.0, m.d_m, 0.0])
                kf.P = np.diag([R[0, 0], R[1, 1], 4.0, R[2, 2], 0.25])
    assert tracker.stats.rejected_gate == 0
    assert sorted(tracker.ids) == ["a", "b", "c"]
    for i, vid in enumerate(tracker.ids):
        np.testing.assert_allclose(tracker.x[i], refs[vid].x.ravel(), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(tracker.P[i], refs[vid].P, rtol=1e-9, atol=1e-12)
    # and the estimate beats the sensor: speed within 0.15 m/s (sensor noise 0.2), position within 0.3 m
    a = tracker.x[tracker.ids.index("a")]
    t = 5.9
    assert a[1] == pytest.approx(30.0 + 0.5 * t, abs=0.15)
    assert a[0] == pytest.approx(100.0 + 30.0 * t + 0.25 * t * t, abs=0.3)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-5, 5), st.floats(-3, 3), st.floats(-1, 1), st.booleans()), min_size=5, max_size=60))
def test_covariance_stays_symmetric_positive_semidefinite(noise: list) -> None:
    tracker = Tracker(DT, SensorConfig(position_noise_m=0.5, speed_noise_mps=0.3), lane_of_d)
    for k, (ds, dv, dd, seen) in enumerate(noise):
        tracker.step([meas("a", 100 + 25 * k * DT + ds, 3.5 + dd, 25 + dv)] if seen or k == 0 else [])
        for P in tracker.P:
            assert np.allclose(P, P.T, atol=1e-9)
            assert np.linalg.eigvalsh(0.5 * (P + P.T)).min() >= -1e-9


def test_nan_and_absurd_measurements_are_rejected_and_never_propagated() -> None:
    tracker = Tracker(DT, SensorConfig(), lane_of_d)
    for k in range(5):
        tracker.step([meas("a", 100 + 25 * k * DT, 0.0, 25.0)])
    before = tracker.x.copy()
    tracks = tracker.step([meas("a", math.nan, 0.0, 25.0)])
    assert all(math.isfinite(v) for v in tracker.x.ravel())
    assert tracks[0].since_update_s == pytest.approx(DT) and tracks[0].s_m == pytest.approx(before[0, 0] + 25 * DT, abs=0.1)
    tracker.step([meas("a", 200.0, 0.0, 400.0)])  # 400 m/s: absurd
    tracker.step([meas("a", 100 + 25 * 0.7, math.inf, 25.0)])
    assert tracker.stats.rejected_non_finite == 2 and tracker.stats.rejected_absurd == 1
    assert all(math.isfinite(v) for v in tracker.x.ravel()) and all(math.isfinite(v) for v in tracker.P.ravel())


def test_track_lifecycle_confirm_coast_delete() -> None:
    cfg = SensorConfig(confirm_hits=3, coast_s=1.0)
    tracker = Tracker(DT, cfg, lane_of_d)
    confirmed = [tracker.step([meas("a", 100 + 2.5 * k, 0.0, 25.0)])[0].confirmed for k in range(4)]
    assert confirmed == [False, False, True, True]
    # the vehicle disappears: the track coasts at its speed for 1 s, then is deleted
    for k in range(1, 11):
        (tr,) = tracker.step([])
        assert tr.s_m == pytest.approx(100 + 2.5 * 3 + 2.5 * k, abs=0.2)
    assert tracker.step([]) == [] and tracker.stats.deleted == 1


def test_teleported_vehicle_gets_a_new_track() -> None:
    tracker = Tracker(DT, SensorConfig(), lane_of_d)
    for k in range(10):
        tracker.step([meas("a", 100 + 2.5 * k, 0.0, 25.0)])
    for k in range(3):
        tracks = tracker.step([meas("a", 900 + 2.5 * k, 7.0, 25.0)])
    assert tracker.stats.rejected_gate == 3 and tracker.stats.restarts == 1
    assert tracks[0].s_m == pytest.approx(905.0) and tracks[0].lane == 2 and not tracks[0].confirmed


def state(vid: str, vtype: str, s: float, lane: int, speed: float = 25.0, length: float = 4.5) -> VehicleState:
    return VehicleState(
        vehicle_id=vid, vtype=vtype, x_m=s, y_m=lane * 3.5, yaw_rad=0.0, s_m=s, d_m=lane * 3.5, lane=lane, on_ramp=False,
        speed_mps=speed, accel_mps2=0.0, length_m=length, width_m=1.8,
    )  # fmt: skip


def test_sensor_range_and_occlusion() -> None:
    ego = state("ego", "ego", 500.0, 1)
    others = (
        state("far", "car", 750.0, 1), state("behind_far", "car", 350.0, 1),
        state("truck", "truck", 540.0, 0, length=16.5), state("hidden", "car", 600.0, 0), state("beside", "car", 600.0, 2),
    )  # fmt: skip
    snap = WorldSnapshot(step=1, t_s=0.1, ego=ego, others=others)
    seen = {m.vehicle_id for m in sense(snap, SensorConfig())}
    assert seen == {"truck", "hidden", "beside"}
    seen = {m.vehicle_id for m in sense(snap, SensorConfig(occlusion=True))}
    assert seen == {"truck", "beside"}, "the truck hides the car beyond it in its lane"
    noisy = sense(snap, SensorConfig(position_noise_m=1.0), np.random.default_rng(0))
    assert any(abs(m.s_m - 600.0) > 1e-3 for m in noisy if m.vehicle_id == "beside")


def test_bad_sensor_config_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"sensor\.front_range_m must be a positive number"):
        SensorConfig(front_range_m=0.0)
