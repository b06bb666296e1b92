"""Bi-level backend, lower level and building blocks (thesis (3.45)–(3.46), Remark 9, (3.53)–(3.55))."""
import numpy as np
import pytest
from scipy.integrate import quad

from cinecopter_ros.planning.bilevel.basis import derivative_row, gram, to_local_time
from cinecopter_ros.planning.bilevel.checkpoints import CheckpointConstraints
from cinecopter_ros.planning.bilevel.dense import piece_supremum
from cinecopter_ros.planning.bilevel.initialization import initial_durations
from cinecopter_ros.planning.bilevel.lower_level import LowerLevel, LowerLevelError
from cinecopter_ros.planning.bilevel.options import BilevelOptions, bebop2_drag
from cinecopter_ros.planning.bilevel.window import Window
from cinecopter_ros.planning.trajectory import PolynomialPiece

B1 = np.array([[0, 0, 2], [10, 0, 2], [15, 8, 2], [25, 8, 2.0]])


def window(points, types, radii=None, corridors=None, speeds=None):
    points = np.asarray(points, dtype=float)
    N = len(points) - 1
    return Window(points, tuple(types), np.zeros(N + 1) if radii is None else np.asarray(radii, float),
                  np.ones(N) if corridors is None else np.asarray(corridors, float),
                  np.ones(N) if speeds is None else np.asarray(speeds, float), tuple(range(1, N + 1)))


def test_gram_matches_quadrature():
    n = 7
    for r in (0, 1, 3, 4):
        G = gram(r, n)
        for j, k in ((3, 5), (7, 7), (4, 6)):
            val = quad(lambda t: derivative_row(t, r, n)[j] * derivative_row(t, r, n)[k], 0, 1)[0]
            assert G[j, k] == pytest.approx(val, rel=1e-12, abs=1e-12)


def test_rest_to_rest_piece_is_the_minimum_jerk_quintic():
    # Euler-Lagrange of ∫ x'''² with p, v, a fixed at both ends: the quintic d (10τ³ − 15τ⁴ + 6τ⁵).
    ll = LowerLevel(window([[0, 0, 5], [100, 0, 5]], ["stop", "stop"]), BilevelOptions())
    sol = ll.solve(np.array([187.5]))
    C = sol.coefficients(7)[0]
    assert C[0] == pytest.approx([0, 0, 0, 1000, -1500, 600, 0, 0], abs=1e-7)
    assert C[2] == pytest.approx([5, 0, 0, 0, 0, 0, 0, 0], abs=1e-9)
    # ∫ jerk² dt = d² · 720 / T⁵ for the quintic
    assert sol.cost == pytest.approx(100.0 ** 2 * 720.0 / 187.5 ** 5, rel=1e-9)


@pytest.mark.slow
def test_fixed_time_minimum_jerk_equals_minsnap_trajectories():
    """Same waypoints, times and end conditions (rest at both ends, positions at the connections, C²).

    The C² minimum-jerk optimum has continuous jerk and snap at the connections (natural conditions of the jerk
    integral at a fixed-position knot), so it equals minsnap's closed form with 4 continuous orders, and its
    constrained (Mellinger-Kumar QP) form with 3. Its closed form with 3 continuous orders is another trajectory
    (the snap jumps at the connections) and is not compared."""
    ms = pytest.importorskip("minsnap_trajectories")
    pts = np.array([[0, 0, 1], [4, 1, 2], [7, -2, 3], [12, 0, 1.0]])
    dts = np.array([3.0, 2.5, 4.0])
    times = np.concatenate([[0.0], np.cumsum(dts)])
    refs = [ms.Waypoint(time=float(t), position=p) for t, p in zip(times, pts)]
    closed = ms.generate_trajectory(refs, degree=7, idx_minimized_orders=3, num_continuous_orders=4,
                                    algorithm="closed-form")
    qp = ms.generate_trajectory(refs, degree=7, idx_minimized_orders=3, num_continuous_orders=3,
                                algorithm="constrained", optimize_options={"tol": 1e-14, "options": {"maxiter": 5000}})
    # Ours: stop - lock - lock - stop, corridors made inactive (the outside library has none).
    ll = LowerLevel(window(pts, ["stop", "lock", "lock", "stop"], corridors=[1e3] * 3), BilevelOptions(eps_corr=1e3))
    sol = ll.solve(dts)
    assert sol.active.size == 0
    t = np.linspace(0.0, times[-1], 801)
    C = sol.coefficients(7)
    pieces = [PolynomialPiece(times[i], times[i + 1], to_local_time(C[i].T, dts[i]), i + 1) for i in range(3)]
    idx = np.clip(np.searchsorted(times, t, side="right") - 1, 0, 2)
    ours = np.array([pieces[i].evaluate(np.array([tt]))[0] for i, tt in zip(idx, t)])
    for ref in (closed, qp):
        theirs = ms.compute_trajectory_derivatives(ref, t, 1)[0]
        assert np.abs(ours - theirs).max() < 1e-6


def _fd_check(ll, dt, h=1e-6):
    sol = ll.solve(dt)
    dx = ll.sensitivity(sol)
    fd = np.zeros_like(dx)
    for k in range(dt.size):
        e = np.zeros(dt.size)
        e[k] = h * dt[k]
        fd[:, k] = (ll.solve(dt + e).x - ll.solve(dt - e).x) / (2 * e[k])
    return sol, dx, fd


def test_kkt_sensitivities_match_finite_differences_with_active_corridor():
    # Benchmark 1 geometry, tight corridors so that some corridor / sphere rows are active.
    ll = LowerLevel(window(B1, ["stop", "lock", "sphere", "stop"], radii=[0, 0, 2, 0], corridors=[0.3, 0.3, 0.3]),
                    BilevelOptions())
    sol, dx, fd = _fd_check(ll, np.array([8.0, 5.0, 12.0]))
    assert sol.active.size > 0  # the sensitivity is exercised with an active set
    assert np.abs(dx - fd).max() <= 1e-5 * max(1.0, np.abs(dx).max())


def test_contouring_cost_gradient_by_the_envelope_theorem():
    opts = BilevelOptions(variant="contouring")
    ll = LowerLevel(window(B1, ["stop", "lock", "sphere", "stop"], radii=[0, 0, 2, 0], speeds=[2, 3, 1]), opts)
    dt = np.array([6.0, 4.0, 11.0])
    sol = ll.solve(dt)
    grad = ll.cost_gradient(sol)
    fd = np.zeros(3)
    for k in range(3):
        e = np.zeros(3)
        # h = 1e-4: at 1e-5 the lower level's solver tolerance (noise ~1e-10 on the cost) dominates the central
        # difference; at 1e-4 its truncation error is still below the assertion's tolerance
        e[k] = 1e-4
        fd[k] = (ll.solve(dt + e).cost - ll.solve(dt - e).cost) / 2e-4
    assert grad == pytest.approx(fd, rel=1e-5, abs=1e-7)


@pytest.mark.parametrize("reading,half", [("inscribed", 1 / np.sqrt(3)), ("literal", 1 / (2 * np.sqrt(3)))])
def test_sphere_box_reading(reading, half):
    # A sharp corner at a sphere waypoint of radius 3: the min-jerk path cuts it and sits on the box.
    pts = [[0, 0, 0], [20, 0, 0], [20, 20, 0]]
    ll = LowerLevel(window(pts, ["stop", "sphere", "stop"], radii=[0, 3, 0], corridors=[5, 5]),
                    BilevelOptions(box_reading=reading))
    sol = ll.solve(np.array([10.0, 10.0]))
    C = sol.coefficients(7)
    end = C[0] @ derivative_row(1.0, 0, 7)
    dev = np.abs(end - np.array(pts[1]))
    # the box is active, inside by the lower level's tightening of its rows (2e-8 (1 + |h|): 5e-7 m here)
    assert 3 * half - 1e-6 < dev.max() <= 3 * half
    assert np.linalg.norm(end - pts[1]) <= 3.0


def test_checkpoint_speed_of_the_quintic_on_the_thesis_grid():
    # τ_j = j/9: the largest gridded speed of the quintic is at τ = 4/9 (or 5/9): 30·16·25/6561 · d/T.
    ll = LowerLevel(window([[0, 0, 5], [100, 0, 5]], ["stop", "stop"]), BilevelOptions())
    T = 182.0
    sol = ll.solve(np.array([T]))
    cons = CheckpointConstraints([1.0], 1.0, 0.3, 0.5, 7, 10)
    v, _ = cons.derivatives(sol.coefficients(7), np.array([T]), 1)
    assert np.linalg.norm(v[0], axis=1).max() == pytest.approx(12000 / 6561 * 100 / T, rel=1e-12)


def test_exact_supremum_between_checkpoints():
    T = 182.0
    c = np.zeros((8, 3))
    c[3:6, 0] = 100 * np.array([10, -15, 6]) / T ** np.arange(3, 6)
    sup, t = piece_supremum(PolynomialPiece(0.0, T, c, 1), "speed")
    assert sup == pytest.approx(1.875 * 100 / T, rel=1e-12)
    assert t == pytest.approx(T / 2, rel=1e-9)
    acc, _ = piece_supremum(PolynomialPiece(0.0, T, c, 1), "acceleration")
    assert acc == pytest.approx(10 / np.sqrt(3) * 100 / T ** 2, rel=1e-9)  # quintic peak acceleration


def test_initializations_table_3_1():
    d, nu = np.array([100.0, 1.0]), np.array([1.0, 2.0])
    assert initial_durations("arbitrary", d, nu, 1.0, 7.0) == pytest.approx([7.0, 7.0])
    assert initial_durations("constant_speed", d, nu, 1.0) == pytest.approx([100.0, 0.5])
    # (3.55): cruise branch d/ν + ν/a = 101; short branch (ν²/a = 4 > 1) 2√(d/a) = 2
    assert initial_durations("bob", d, nu, 1.0) == pytest.approx([101.0, 2.0])
    with pytest.raises(ValueError, match="initialization"):
        initial_durations("random", d, nu, 1.0)


def test_options_and_drag():
    lam = bebop2_drag()
    assert lam == pytest.approx((0.2, 0.2, 0.3))  # c = (0.10, 0.10, 0.15) N/(m/s), m = 0.5 kg
    assert np.all(BilevelOptions().drag_vector() == 0)  # auto: drag only with a wind
    assert BilevelOptions(wind=(0, 5, 0)).drag_vector() == pytest.approx(lam)
    assert BilevelOptions(drag_mode="on", drag=(0.1, 0.1, 0.1)).drag_vector() == pytest.approx([0.1] * 3)
    for bad in ({"variant": "fast"}, {"degree": 4}, {"wind": (1, 2)}, {"drag": (-1, 0, 0)}):
        with pytest.raises(ValueError, match="bilevel options"):
            BilevelOptions(**bad).validated()


def test_bad_durations_raise_a_lower_level_error():
    ll = LowerLevel(window([[0, 0, 5], [10, 0, 5]], ["stop", "stop"]), BilevelOptions())
    for dt in ([0.0], [np.nan], [1.0, 2.0]):
        with pytest.raises(LowerLevelError, match="durations"):
            ll.solve(np.array(dt))


def test_the_dual_active_set_proposal_gives_osqps_solution_and_proves_infeasibility_at_once():
    """The lower level's active set comes from DAQP before OSQP: the certified solution is the same (the QP's
    unique optimum), found without an OSQP call from a cold start; a QP infeasible at its durations (a constrained
    start crossing a 0.3 m corridor at 8 m/s) is refused by both with a LowerLevelError."""
    w = window(B1, ["stop", "lock", "sphere", "stop"], radii=[0, 0, 2, 0], corridors=[0.3, 0.3, 0.3])
    rng = np.random.default_rng(5)
    for dt in [np.array([8.0, 5.0, 12.0])] + [rng.uniform(3.0, 15.0, 3) for _ in range(5)]:
        auto = LowerLevel(w, BilevelOptions()).solve(dt)
        ref = LowerLevel(w, BilevelOptions(lower_solver="osqp")).solve(dt)
        assert auto.osqp_calls == 0 and ref.osqp_calls >= 1
        np.testing.assert_array_equal(np.sort(auto.active), np.sort(ref.active))
        assert np.abs(auto.x - ref.x).max() <= 1e-8 * max(1.0, np.abs(ref.x).max())
    opts = BilevelOptions()
    start = np.zeros((opts.continuity, 3))
    start[0] = [0.0, 8.0, 0.0]  # across the first leg, which runs along x
    fast = Window(B1[:3], ("constrained", "lock", "stop"), np.zeros(3), np.full(2, 0.3), np.ones(2), (1, 2), start,
                  B1[0])
    for lower_solver, says in (("auto", "DAQP: the QP is infeasible"), ("osqp", "OSQP: primal infeasible")):
        with pytest.raises(LowerLevelError, match=says):
            LowerLevel(fast, BilevelOptions(lower_solver=lower_solver)).solve(np.array([0.5, 3.0]))
