"""B-spline mathematics (thesis §4.2), compact representation (§4.3) and Proposition 3 initialization (App. C)."""
import casadi as ca
import numpy as np
import pytest

from cinecopter_ros.flightplan.prepared import Limits
from cinecopter_ros.planning.bspline import (clamped_bspline, derivative_control_points, derivative_matrix,
                                             integral_control_points, integral_matrix, knots_from_steps)
from cinecopter_ros.planning.corridor import corridor_inequalities, lateral_basis
from cinecopter_ros.planning.initialization import (bob_rest_to_rest, insert_knots, rest_to_rest_piece,
                                                    time_scale_factor, uniform_rest_to_rest)
from cinecopter_ros.planning.piecewise import (PieceLayout, end_derivatives, pack, reconstruct, reduce_pieces,
                                               start_control_points, stop_gamma, unpack)

K, N_CTRL = 4, 10


@pytest.fixture
def spline():
    rng = np.random.default_rng(3)
    dtau = rng.uniform(0.2, 3.0, N_CTRL - K + 1)
    P = rng.normal(size=(3, N_CTRL + 1)) * 5
    return P, dtau


def test_knots_are_clamped_and_rebuild_the_steps():
    tau = knots_from_steps([1.0, 2.0, 0.5], 3, t0=10.0)
    assert tau.tolist() == [10, 10, 10, 10, 11, 13, 13.5, 13.5, 13.5, 13.5]


@pytest.mark.parametrize("l", [1, 2, 3, 4])
def test_derivative_control_points_match_scipy(spline, l):
    P, dtau = spline
    ref = clamped_bspline(P, dtau, K).derivative(l).c[:N_CTRL + 1 - l].T
    ours = derivative_control_points(P, dtau, K, l)
    assert ours.shape == (3, N_CTRL + 1 - l)
    np.testing.assert_allclose(ours, ref, atol=1e-11 * np.abs(ref).max())
    # Matrix form (4.14)-(4.18): P^(l) = P D_1 ... D_l.
    D = np.eye(N_CTRL + 1)
    for q in range(1, l + 1):
        D = D @ derivative_matrix(dtau, K, q)
    np.testing.assert_allclose(P @ D, ours, atol=1e-11 * np.abs(ref).max())


def test_derivative_control_points_symbolic_equals_numeric(spline):
    P, dtau = spline
    x = ca.SX.sym("t", dtau.size)
    f = ca.Function("f", [x], [derivative_control_points(ca.DM(P), x, K, 3)])
    np.testing.assert_allclose(np.asarray(f(dtau)), derivative_control_points(P, dtau, K, 3), rtol=1e-12)


def test_integral_control_points_match_scipy_antiderivative(spline):
    P, dtau = spline
    Q = integral_control_points(P, dtau, K)
    anti = clamped_bspline(P, dtau, K).antiderivative(1)
    np.testing.assert_allclose(Q, anti.c[:Q.shape[1]].T, atol=1e-12 * np.abs(Q).max())
    np.testing.assert_allclose(P @ integral_matrix(dtau, K, 1), Q, atol=1e-12 * np.abs(Q).max())
    # Differentiating the integral gives back P (4.13) after (4.22).
    np.testing.assert_allclose(derivative_control_points(Q, dtau, K + 1, 1), P, atol=1e-12 * np.abs(P).max())


def test_end_point_evaluates_to_last_control_point(spline):
    P, dtau = spline
    s = clamped_bspline(P, dtau, K)
    np.testing.assert_allclose(s(dtau.sum()), P[:, -1], atol=1e-12)  # Remark 12: left limit


def test_start_and_end_derivatives_invert_each_other(spline):
    P, dtau = spline
    s = clamped_bspline(P, dtau, K)
    gamma_end = end_derivatives(P, dtau, K, 3)
    T = dtau.sum()
    for l in range(4):
        np.testing.assert_allclose(gamma_end[:, l], s.derivative(l)(T - 1e-12) if l else s(T), rtol=1e-6, atol=1e-6)
    gamma_start = np.stack([s(0.0)] + [s.derivative(l)(0.0) for l in range(1, 4)], axis=1)
    np.testing.assert_allclose(start_control_points(gamma_start, dtau, K, 3), P[:, :4], atol=1e-10)


def test_reduced_counts_and_decision_size_benchmark1():
    lay = PieceLayout("stop", ("lock", "sphere", "stop"))
    assert lay.reduced_counts() == [6, 7, 3]
    assert lay.n_variables() == 69  # 21 knot steps + 3 (6 + 7 + 3), digest §3.1


def test_reconstruction_is_C3_at_lock_and_sphere_connections():
    rng = np.random.default_rng(7)
    lay = PieceLayout("stop", ("lock", "sphere", "sphere", "stop"))
    W = rng.normal(size=(3, 5)) * 10
    dtaus = [rng.uniform(0.5, 2.0, 7) for _ in range(4)]
    red = [rng.normal(size=(3, m)) * 10 for m in lay.reduced_counts()]
    pieces = reconstruct(lay, dtaus, red, W, stop_gamma(W[:, 0], 3))
    t0 = 0.0
    splines = []
    for P, d in zip(pieces, dtaus):
        splines.append(clamped_bspline(P, d, K, t0))
        t0 += d.sum()
    np.testing.assert_allclose(pieces[0][:, :4], np.repeat(W[:, :1], 4, 1))  # stop start
    np.testing.assert_allclose(pieces[0][:, -1], W[:, 1])  # lock end
    np.testing.assert_allclose(pieces[-1][:, -4:], np.repeat(W[:, -1:], 4, 1))  # stop end
    for a, b in zip(splines[:-1], splines[1:]):
        t = b.t[K]
        for l in range(4):
            left = a.derivative(l)(t) if l else a(t)
            right = b.derivative(l)(t) if l else b(t)
            assert np.abs(left - right).max() < 1e-9 * max(1.0, np.abs(left).max())
    # pack/unpack and reduce are inverses of reconstruct.
    x = pack(lay, dtaus, red)
    d2, r2 = unpack(lay, x)
    assert np.array_equal(pack(lay, d2, r2), x)
    for a, b in zip(reduce_pieces(lay, pieces), red):
        np.testing.assert_allclose(a, b)


def test_bob_rest_to_rest_matches_appendix_c_with_cruise():
    P, dtau = bob_rest_to_rest([0, 0, 0], [100, 0, 0], 1.0, 1.0, 0.3)
    np.testing.assert_allclose(P[0], [0, 0, 0, 0, 25, 50, 75, 100, 100, 100, 100], atol=1e-9)  # (C.9)
    da = (1.0 / (2 * 0.135)) ** (1 / 3)
    np.testing.assert_allclose(dtau[[0, 1, 2]], [da, 2 * da, da])
    assert dtau.sum() == pytest.approx(100.0 + 4 * da)  # d/v + 4Δa
    assert dtau.sum() == pytest.approx(106.19, abs=0.01)  # digest §4.3 [computed]
    v = derivative_control_points(P, dtau, 4, 1)
    assert np.linalg.norm(v, axis=0).max() == pytest.approx(1.0)


def test_bob_rest_to_rest_without_cruise_uses_corrected_steps():
    d = 2.0
    P, dtau = bob_rest_to_rest([0, 0, 0], [0, 0, d], 5.0, 1.0, 0.3)
    da = (d / (8 * 0.135)) ** 0.25
    np.testing.assert_allclose(dtau, [da, 2 * da, da / 2, da / 2, da, 2 * da, da])  # (4.65b), 6th step 2Δa
    np.testing.assert_allclose(P[2] / d, [0, 0, 0, 0, 0.21875, 0.46875, 0.71875, 1, 1, 1, 1], atol=1e-9)  # (C.17)
    s = clamped_bspline(P, dtau, 4)
    assert np.abs(s.derivative(3)(dtau.sum())).max() < 1e-9  # final jerk zero


@pytest.mark.parametrize("limits", [Limits(1.0, 0.3, 0.5), Limits(1.0, 3.0, 0.5), Limits(4.0, 4.0, 0.2)])
def test_time_scaled_rest_to_rest_respects_every_bound(limits):
    nu = 3.0
    P, dtau = rest_to_rest_piece([0, 0, 0], [20, 5, -3], nu, limits, 4, 10, 3)
    bounds = (nu, limits.max_acceleration, limits.max_jerk, limits.max_snap)
    for l, b in enumerate(bounds, start=1):
        assert np.linalg.norm(derivative_control_points(P, dtau, 4, l), axis=0).max() <= b
    assert time_scale_factor(P, dtau, 4, bounds, headroom=0.0) == 1.0
    if limits.max_jerk == 3.0:  # s = 3 j²/(2a) = 13.5 > s_max: Proposition 3 alone would break the snap bound
        P0, d0 = bob_rest_to_rest([0, 0, 0], [20, 5, -3], nu, limits.max_acceleration, limits.max_jerk)
        assert np.linalg.norm(derivative_control_points(P0, d0, 4, 4), axis=0).max() > limits.max_snap


def test_knot_insertion_keeps_the_curve_and_bounds():
    P, dtau = bob_rest_to_rest([0, 0, 0], [50, 0, 0], 2.0, 1.0, 0.3)
    P2, d2 = insert_knots(P, dtau, 4, 14)
    assert P2.shape == (3, 15) and d2.size == 11
    t = np.linspace(0, dtau.sum(), 200)
    np.testing.assert_allclose(clamped_bspline(P2, d2, 4)(t), clamped_bspline(P, dtau, 4)(t), atol=1e-9)
    for l in range(1, 5):
        assert (np.linalg.norm(derivative_control_points(P2, d2, 4, l), axis=0).max()
                <= np.linalg.norm(derivative_control_points(P, dtau, 4, l), axis=0).max() + 1e-12)


def test_uniform_rest_to_rest_is_equally_spaced():
    P, d = uniform_rest_to_rest([0, 0, 0], [100, 0, 0], 4, 10, 3)
    np.testing.assert_allclose(P[0], [0, 0, 0, 0, 25, 50, 75, 100, 100, 100, 100])
    c = time_scale_factor(P, d, 4, (1.0, 1.0, 0.3, 0.5), headroom=0.0)
    assert 7 * c == pytest.approx(175.0)  # uniform optimum of the digest (§5.2, T = 175 s)


@pytest.mark.parametrize("u", [[0, 0, 1.0], [1.0, 0, 0], [0.6, 0.8, 0]])
def test_inscribed_prism_is_inside_the_cylinder(u):
    u = np.asarray(u)
    ex, ey = lateral_basis(u)
    assert abs(ex @ u) < 1e-12 and abs(ey @ u) < 1e-12 and abs(ex @ ey) < 1e-12
    Lam, lam = corridor_inequalities(np.zeros(3), 10 * u, 2.0, 8, 0.0)
    # Vertices of the inscribed octagon are on the circle, the edge midpoints at r cos(π/8).
    for ang in np.linspace(0, 2 * np.pi, 17):
        p = 5 * u + 2.0 * (np.cos(ang) * ex + np.sin(ang) * ey)
        inside = np.all(Lam @ p - lam <= 1e-9)
        assert inside == bool(np.isclose(ang % (np.pi / 4), 0) or np.isclose(ang % (np.pi / 4), np.pi / 4))
        q = 5 * u + 2.0 * np.cos(np.pi / 8) * (np.cos(ang) * ex + np.sin(ang) * ey)
        assert np.all(Lam @ q - lam <= 1e-9)
    assert np.any(Lam @ (10.5 * u) - lam > 0)  # beyond the end of the leg


def test_brake_to_rest_keeps_the_state_and_respects_the_bounds():
    from cinecopter_ros.planning.initialization import brake_to_rest_piece

    gamma = np.array([[0.0, 2.0, 0.3, 0.05], [0.0, 0.5, 0.0, 0.0], [5.0, 0.0, 0.0, 0.0]])  # columns ζ, ζ', ζ'', ζ'''
    lim = Limits(1.0, 0.3, 0.5)
    P, dtau = brake_to_rest_piece(gamma, lim, 3.0, 4, 10, 3)
    s = clamped_bspline(P, dtau, 4)
    np.testing.assert_allclose(s(0.0), gamma[:, 0], atol=1e-12)
    for l in range(1, 4):
        np.testing.assert_allclose(s.derivative(l)(0.0), gamma[:, l], atol=1e-9)
        assert np.abs(s.derivative(l)(dtau.sum())).max() < 1e-9  # at rest at the end
    for l, b in enumerate((3.0, 1.0, 0.3, 0.5), start=1):
        assert np.linalg.norm(derivative_control_points(P, dtau, 4, l), axis=0).max() <= b
