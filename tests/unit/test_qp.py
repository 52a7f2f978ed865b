"""The longitudinal QP: structure, physical expectations, properties, and failures reported as such."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_sim.planning import clarabel_solver
from coop_sim.planning.qp import QPTemplate, build, consistent_initial_accel

TPL = QPTemplate(16, 0.5, with_follower=False)
TPL_F = QPTemplate(16, 0.5, with_follower=True)
N = 16
FREE = np.full(N, np.inf)
NO_FOLLOWER = np.full(N, -np.inf)


def solve(s0=0.0, v0=25.0, a0=0.0, v_ref=30.0, upper=FREE, lower=NO_FOLLOWER, tpl=TPL):
    res = clarabel_solver.solve(build(tpl, s0_m=s0, v0_mps=v0, a0_mps2=a0, v_ref_mps=v_ref, leader_bound_m=upper, follower_bound_m=lower))
    x = res.x
    return res, x[tpl.s(0) : tpl.s(N) + 1], x[tpl.v(0) : tpl.v(N) + 1], x[tpl.a(0) : tpl.a(N) + 1]


def leader(gap_m: float, speed_mps: float, ego_v: float = 30.0) -> np.ndarray:
    """Upper bound of a leader whose rear is ``gap_m`` ahead of the ego's front (ego length 4.8 m)."""
    t = TPL.times()[1:]
    return gap_m + 2.4 + speed_mps * t - 3.0  # minus the standstill gap, like the planner's bounds


def test_structure() -> None:
    P = TPL.P.tocoo()
    assert (P.row <= P.col).all(), "P is upper triangular"
    assert TPL.A.shape == (TPL.n_eq + TPL.n_ineq, TPL.n_vars)
    assert TPL_F.n_vars == TPL.n_vars + N
    qp = build(TPL, s0_m=0, v0_mps=20, a0_mps2=0, v_ref_mps=25, leader_bound_m=FREE, follower_bound_m=NO_FOLLOWER)
    safe, comf, _ = TPL.bound_rows
    assert np.isinf(qp.b[safe]).all() and np.isinf(qp.b[comf]).all(), "inactive bounds are infinite"
    assert np.isfinite(qp.b[: TPL.n_eq]).all()


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="v0_mps = nan"):
        build(TPL, s0_m=0, v0_mps=math.nan, a0_mps2=0, v_ref_mps=25, leader_bound_m=FREE, follower_bound_m=NO_FOLLOWER)
    with pytest.raises(ValueError, match="NaN"):
        build(TPL, s0_m=0, v0_mps=1, a0_mps2=0, v_ref_mps=25, leader_bound_m=np.full(N, np.nan), follower_bound_m=NO_FOLLOWER)
    with pytest.raises(ValueError, match="with_follower"):
        build(TPL, s0_m=0, v0_mps=1, a0_mps2=0, v_ref_mps=25, leader_bound_m=FREE, follower_bound_m=np.zeros(N))


def test_infeasible_problem_is_reported_not_used() -> None:
    # an initial deceleration beyond what the jerk limit can bring back within bounds: no solution
    res, *_ = solve(a0=-20.0)
    assert not res.ok and res.status != "Solved" and math.isinf(res.cost)


@pytest.fixture
def refinement_used(monkeypatch) -> list[bool]:
    """Whether each fresh Clarabel solve (``clarabel_solver._solve``) had iterative refinement on."""
    used: list[bool] = []
    real = clarabel_solver._solve

    def spy(qp, options):  # type: ignore[no-untyped-def]
        used.append(options.iterative_refinement_enable)
        return real(qp, options)

    monkeypatch.setattr(clarabel_solver, "_solve", spy)
    return used


def _infeasible():
    """An initial deceleration beyond what the jerk limit can bring back within bounds."""
    return build(TPL, s0_m=0.0, v0_mps=25.0, a0_mps2=-20.0, v_ref_mps=30.0, leader_bound_m=leader(60.0, 22.0), follower_bound_m=NO_FOLLOWER)


def test_a_solve_that_fails_without_refinement_is_done_again_with_it(refinement_used) -> None:
    used = refinement_used
    res, *_ = solve(a0=-20.0)  # infeasible: both attempts fail, the second one is reported
    assert used == [False, True] and not res.ok
    used.clear()
    res, *_ = solve()
    assert used == [False] and res.ok, "a solve that succeeds is not repeated"


def test_free_road_accelerates_to_the_reference_within_limits() -> None:
    res, s, v, a = solve(v0=25.0, v_ref=30.0)
    assert res.ok
    assert v[-1] == pytest.approx(30.0, abs=0.5)
    assert a.max() <= TPL.limits.a_max_mps2 + 1e-6


def test_stopped_obstacle_ahead_is_approached_safely_without_using_the_safety_slack() -> None:
    # an obstacle whose rear is 120 m ahead at 25 m/s: 2.6 m/s^2 average braking is enough
    res, s, v, a = solve(v0=25.0, v_ref=30.0, upper=leader(120.0, 0.0))
    assert res.ok
    bound = 120.0 + 2.4 - 3.0
    assert (s[1:] + TPL.limits.t_safe_s * v[1:] <= bound + 1e-3).all(), "it could stop behind it at every knot"
    assert v[-1] < 10.0
    slack = res.x[TPL.slack(0, 1) : TPL.slack(0, N) + 1]
    assert slack.max() < 1e-3
    assert a.min() > -6.0


def test_cut_in_at_one_second_gap_is_resolved_gently() -> None:
    # a car cuts in 20 m ahead at 25 m/s while the ego drives 28 m/s: keep it comfortable and safe
    res, s, v, a = solve(v0=28.0, v_ref=28.0, upper=leader(20.0, 25.0, 28.0))
    assert res.ok
    assert -3.5 < a.min() < -0.5


@settings(max_examples=60, deadline=None)
@given(
    v0=st.floats(0.0, 40.0),
    a0=st.floats(-4.0, 2.0),
    v_ref=st.floats(5.0, 38.0),
    gap=st.one_of(st.none(), st.floats(-5.0, 150.0)),
    lead_v=st.floats(0.0, 40.0),
)
def test_solutions_respect_speed_accel_and_jerk_bounds(v0, a0, v_ref, gap, lead_v) -> None:
    a0 = consistent_initial_accel(v0, a0, TPL)
    upper = FREE if gap is None else leader(gap, lead_v)
    res, s, v, a = solve(v0=v0, a0=a0, v_ref=v_ref, upper=upper)
    assert res.ok, res.status
    lim = TPL.limits
    tol = 1e-5
    assert (v[1:] >= -tol).all() and (v[1:] <= lim.v_max_mps + tol).all()
    assert (a[1:] >= lim.a_min_mps2 - tol).all() and (a[1:] <= lim.a_max_mps2 + tol).all()
    assert (np.abs(np.diff(a)) <= lim.j_max_mps3 * TPL.dt_s + tol).all()
    assert s[0] == pytest.approx(0.0, abs=1e-6) and v[0] == pytest.approx(v0, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(gap=st.floats(2.0, 80.0), closer=st.floats(0.5, 30.0), lead_v=st.floats(10.0, 28.0))
def test_a_closer_cut_in_never_gives_less_braking(gap, closer, lead_v) -> None:
    _, _, _, a_far = solve(v0=30.0, v_ref=30.0, upper=leader(gap, lead_v))
    _, _, _, a_near = solve(v0=30.0, v_ref=30.0, upper=leader(max(gap - closer, 0.0), lead_v))
    assert a_near.min() <= a_far.min() + 1e-3


def test_follower_bound_keeps_the_ego_ahead() -> None:
    # a follower 10 m behind at 30 m/s on the target lane: the ego at 26 m/s must speed up or fail softly
    t = TPL.times()[1:]
    lower = -10.0 + 30.0 * t + 4.8 + 0.6 * 30.0
    res, s, v, a = solve(v0=26.0, v_ref=26.0, lower=lower, tpl=TPL_F)
    assert res.ok
    assert a.max() > 1.0, "it accelerates to keep ahead of the follower"


def test_a_contingency_plan_shares_its_first_interval_and_keeps_every_branch_safe() -> None:
    """Two futures: the road stays free, or a car cuts in 30 m ahead at 20 m/s from 1.5 s on. One
    Clarabel problem: the first interval is common (what is executed), each branch keeps its own
    bound, and the shared start hedges: it brakes less than the cut-in branch alone would."""
    from coop_sim.planning.qp import TreeTemplate, build_tree

    tpl = QPTemplate(16, 0.5, with_follower=False)
    times = tpl.times()[1:]
    free = build(
        tpl, s0_m=0.0, v0_mps=30.0, a0_mps2=0.0, v_ref_mps=30.0, leader_bound_m=np.full(16, np.inf), follower_bound_m=np.full(16, -np.inf)
    )
    bound = np.where(times >= 0.7, 30.0 + 20.0 * times - 3.0, np.inf)
    cut = build(tpl, s0_m=0.0, v0_mps=30.0, a0_mps2=0.0, v_ref_mps=30.0, leader_bound_m=bound, follower_bound_m=np.full(16, -np.inf))
    tree = build_tree(TreeTemplate(tpl, 2), [free, cut], np.array([0.5, 0.5]))
    res = clarabel_solver.solve(tree)
    assert res.ok
    x_free, x_cut = tree.branch_x(res.x, 0), tree.branch_x(res.x, 1)
    for idx in (tpl.s(1), tpl.v(1), tpl.a(1)):
        assert x_free[idx] == pytest.approx(x_cut[idx], abs=1e-6), "one shared first interval"
    s_cut, v_cut = x_cut[tpl.s(1) : tpl.s(16) + 1], x_cut[tpl.v(1) : tpl.v(16) + 1]
    slack = x_cut[[tpl.slack(0, i) for i in range(1, 17)]]
    assert np.all(s_cut + tpl.limits.t_safe_s * v_cut - slack <= bound + 1e-5) and slack.max() < 0.5, "the cut-in branch is safe"
    alone = clarabel_solver.solve(cut)
    assert alone.x[tpl.a(1)] < x_cut[tpl.a(1)] < 0.0, "the hedge brakes, less than planning for the cut-in alone"
    assert x_free[tpl.v(16)] > x_cut[tpl.v(16)], "after the shared interval the free branch keeps its speed"


@settings(max_examples=30, deadline=None)
@given(weights=st.lists(st.floats(1e-3, 1.0), min_size=2, max_size=5), follower=st.booleans())
def test_the_tree_hessian_is_the_kronecker_product_of_the_weights_and_the_branch_hessian(weights: list[float], follower: bool) -> None:
    from scipy import sparse

    from coop_sim.planning.qp import TreeTemplate

    tree = TreeTemplate(QPTemplate(8, 0.5, with_follower=follower), len(weights))
    w = np.array(weights) / sum(weights)
    got, want = tree.P(w), sparse.kron(sparse.diags(w), tree.base.P, format="csc")
    # the same matrix, entry for entry in the same order (what Clarabel is given)
    np.testing.assert_array_equal(got.indptr, want.indptr)
    np.testing.assert_array_equal(got.indices, want.indices)
    np.testing.assert_array_equal(got.data, want.data)


def _plain(v0: float, upper: np.ndarray, tpl: QPTemplate = TPL):
    return build(tpl, s0_m=0.0, v0_mps=v0, a0_mps2=0.0, v_ref_mps=30.0, leader_bound_m=upper, follower_bound_m=NO_FOLLOWER)


def test_the_planners_solver_updates_a_kept_solver_and_agrees_with_a_fresh_solve() -> None:
    """Same template, same finite bounds: the kept Clarabel solver is updated (not set up again) and
    its optimum is a fresh solve's within tolerance; other finite bounds or another template get a
    solver of their own; a failure is still reported as such."""
    solver = clarabel_solver.ClarabelSolver()
    first = solver.solve(_plain(28.0, leader(60.0, 22.0)))
    assert first.ok and solver.updated == 0
    for v0, gap, lead_v in [(30.0, 40.0, 20.0), (25.0, 15.0, 25.0), (31.0, 70.0, 18.0)]:
        qp = _plain(v0, leader(gap, lead_v))
        kept, fresh = solver.solve(qp), clarabel_solver.solve(qp)
        assert kept.ok and fresh.ok
        np.testing.assert_allclose(kept.x[: 3 * (N + 1)], fresh.x[: 3 * (N + 1)], atol=1e-4)
        assert kept.cost == pytest.approx(fresh.cost, rel=1e-6)
    assert solver.updated == 3
    partly = np.where(np.arange(N) < 8, leader(40.0, 20.0), np.inf)  # a leader only for the first knots
    assert solver.solve(_plain(30.0, partly)).ok and solver.updated == 3, "other finite bounds: another solver"
    assert solver.solve(_plain(30.0, FREE, TPL_F)).ok and solver.updated == 3, "another template: another solver"
    failed = solver.solve(_infeasible())
    assert not failed.ok and math.isinf(failed.cost)


def test_the_planners_solver_updates_a_contingency_plans_weights() -> None:
    from coop_sim.planning.qp import TreeTemplate, build_tree

    tree_tpl = TreeTemplate(TPL, 2)
    solver = clarabel_solver.ClarabelSolver()
    for w in (0.5, 0.9, 0.1):
        tree = build_tree(tree_tpl, [_plain(30.0, leader(80.0, 28.0)), _plain(30.0, leader(25.0, 20.0))], np.array([w, 1.0 - w]))
        kept, fresh = solver.solve(tree), clarabel_solver.solve(tree)
        assert kept.ok and fresh.ok
        np.testing.assert_allclose(kept.x[: 3 * (N + 1)], fresh.x[: 3 * (N + 1)], atol=1e-4)
    assert solver.updated == 2


def test_the_planners_solver_keeps_at_most_its_bound_of_solvers() -> None:
    solver = clarabel_solver.ClarabelSolver(max_cached=1)
    partly = np.where(np.arange(N) < 8, leader(40.0, 20.0), np.inf)
    for upper in (leader(60.0, 22.0), partly, leader(50.0, 22.0)):
        assert solver.solve(_plain(30.0, upper)).ok
    assert solver.updated == 0 and len(solver._solvers) == 1, "the least recently used one was let go"


def test_a_failed_solve_of_the_planners_solver_leaves_nothing_behind(refinement_used) -> None:
    """The failing QP is retried from scratch with refinement on, its solver is let go, and the next
    QP of the same shape is solved exactly as by a solver that never saw the failure."""
    feasible = _plain(28.0, leader(60.0, 22.0))
    retries = refinement_used
    solver = clarabel_solver.ClarabelSolver()
    assert not solver.solve(_infeasible()).ok and retries == [True] and not solver._solvers
    after, clean = solver.solve(feasible), clarabel_solver.ClarabelSolver().solve(feasible)
    assert after.ok and retries == [True], "a solve that succeeds is not repeated"
    np.testing.assert_array_equal(after.x, clean.x)


def test_the_planners_solver_reports_a_non_finite_bound_other_than_plus_inf_as_a_failure() -> None:
    import dataclasses

    qp = _plain(28.0, leader(60.0, 22.0))
    for bad in (np.nan, -np.inf):
        b = qp.b.copy()
        b[qp.n_eq + 3] = bad  # an inequality row: only +inf means "no bound"
        res = clarabel_solver.ClarabelSolver().solve(dataclasses.replace(qp, b=b))
        assert not res.ok and math.isinf(res.cost)
