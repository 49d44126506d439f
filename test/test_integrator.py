"""Dormand-Prince 5(4): tableau, scipy oracle, analytic solutions, order, dense output, events."""
import math

from forrocket_ros.core import integrator as it
import pytest
from scipy.integrate import solve_ivp


def lotka(t, y):
    return [1.5 * y[0] - y[0] * y[1], -3.0 * y[1] + y[0] * y[1]]


def van_der_pol(t, y):
    return [y[1], 2.0 * (1.0 - y[0] * y[0]) * y[1] - y[0]]


def kepler_2d(t, y):
    r3 = (y[0] * y[0] + y[1] * y[1]) ** 1.5
    return [y[2], y[3], -y[0] / r3, -y[1] / r3]


def oscillator(t, y):
    return [y[1], -y[0]]


def test_tableau_consistency():
    # row sums of A equal C, weights sum to 1, E = B - B4, FSAL row = B (to rounding 1e-15)
    for ci, row in zip(it.C, it.A):
        assert abs(sum(row) - ci) < 1e-15
    assert abs(sum(it.B) - 1.0) < 1e-15
    assert abs(sum(it.B4) - 1.0) < 1e-15
    assert all(abs(e - (b - b4)) < 1e-16 for e, b, b4 in zip(it.E, it.B, it.B4))
    assert all(abs(a - b) < 1e-16 for a, b in zip(it.A[6], it.B[:6]))


def test_dense_output_matrix_interpolates_both_ends():
    # at x = 1 the interpolant's weights are B (it reproduces y_new); its derivative is f_old
    # at x = 0 and f_new (the FSAL stage k7) at x = 1 (to 1e-14: entries up to ~10 stored as
    # floats, summed with weights up to 4)
    for j, row in enumerate(it.P):
        assert abs(sum(row) - it.B[j]) < 1e-14
        assert abs(sum((m + 1) * p for m, p in enumerate(row)) - (1.0 if j == 6 else 0.0)) < 1e-14
        assert row[0] == (1.0 if j == 0 else 0.0)


SCIPY_CASES = [
    # (fun, t_span, y0, rtol, atol)
    (lotka, (0.0, 15.0), [10.0, 5.0], 1e-6, 1e-9),
    (van_der_pol, (0.0, 20.0), [2.0, 0.0], 1e-7, 1e-9),
    (kepler_2d, (0.0, 20.0), [1.0, 0.0, 0.0, 1.2], 1e-9, 1e-12),
]


@pytest.mark.parametrize('fun,t_span,y0,rtol,atol', SCIPY_CASES)
def test_matches_scipy_rk45(fun, t_span, y0, rtol, atol):
    # Same method, same controller and initial-step heuristic: scipy takes the same steps.
    # We require the accepted step count within 2 % and the end state within
    # 1e-3 (atol + rtol |y|): rounding in a different evaluation order only (measured
    # 2e-9 .. 3e-6 of that scale, with identical step and evaluation counts).
    ours = it.solve(fun, t_span, y0, rtol=rtol, atol=atol)
    ref = solve_ivp(fun, t_span, y0, method='RK45', rtol=rtol, atol=atol)
    assert abs(ours.nstep - (len(ref.t) - 1)) <= max(1, 0.02 * ours.nstep)
    for a, b in zip(ours.y[-1], ref.y[:, -1]):
        assert abs(a - b) < 1e-3 * (atol + rtol * abs(b))
    assert ours.t[-1] == t_span[1]


@pytest.mark.parametrize('rtol,bound', [(1e-6, 1e-4), (1e-9, 1e-7), (1e-12, 1e-10)])
def test_harmonic_oscillator_analytic(rtol, bound):
    # global error of a tolerance-controlled solver ~ (number of steps) x local tolerance;
    # over ~3 periods we require |y - cos t| < 100 rtol (measured 1-10 rtol)
    t_end = 20.0
    res = it.solve(oscillator, (0.0, t_end), [1.0, 0.0], rtol=rtol, atol=rtol * 1e-2)
    for t, y in zip(res.t, res.y):
        assert abs(y[0] - math.cos(t)) < bound
        assert abs(y[1] + math.sin(t)) < bound


def test_exponential_decay_analytic():
    res = it.solve(lambda t, y: [-y[0]], (0.0, 10.0), [1.0], rtol=1e-10, atol=1e-14)
    for t, y in zip(res.t, res.y):
        assert abs(y[0] - math.exp(-t)) < 1e-9 * math.exp(-t) * (1.0 + t)


def test_fixed_step_convergence_order_is_five():
    # y' = y cos t, y = exp(sin t): the global error of the 5th-order solution with fixed
    # steps scales as h^5; the fitted log-log slope must lie in [4.5, 5.5]
    def fun(t, y):
        return [y[0] * math.cos(t)]
    # (asymptotic range measured: error ratios 29.6, 31.1, 31.7 per halving, 2^5 = 32;
    # coarser steps are pre-asymptotic, finer ones reach rounding)
    t_end = 10.0
    errors, hs = [], []
    for n in (64, 128, 256, 512):
        h = t_end / n
        t, y = 0.0, [1.0]
        f = fun(t, y)
        for _ in range(n):
            y, f, _, _ = it.rk_step(fun, t, y, f, h)
            t += h
        errors.append(abs(y[0] - math.exp(math.sin(t_end))))
        hs.append(h)
    lx = [math.log(h) for h in hs]
    ly = [math.log(e) for e in errors]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    slope = sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sum((a - mx) ** 2 for a in lx)
    assert 4.5 < slope < 5.5, (slope, errors)


def test_error_estimate_is_fourth_order_local():
    # the embedded estimate is the local error of the 4th-order solution: O(h^5), ratio ~32
    def fun(t, y):
        return [y[0] * math.cos(t)]
    est = []
    for h in (0.2, 0.1):
        _, _, err, _ = it.rk_step(fun, 0.3, [1.0], fun(0.3, [1.0]), h)
        est.append(abs(err[0]))
    assert 20.0 < est[0] / est[1] < 45.0


def test_dense_output_accuracy():
    # the continuous extension is 4th order: inside steps of a rtol = 1e-10 solution the
    # interpolation error stays below 1e-8 (measured ~1e-10)
    solver = it.DormandPrince45(oscillator, 0.0, [1.0, 0.0], rtol=1e-10, atol=1e-12)
    worst = 0.0
    while solver.t < 10.0:
        solver.step()
        sol = solver.dense_output()
        assert sol(solver.t_old) == pytest.approx(solver.y_old, abs=1e-15)
        assert sol(solver.t) == pytest.approx(solver.y, abs=1e-13)
        for k in range(1, 10):
            t = solver.t_old + (solver.t - solver.t_old) * k / 10.0
            worst = max(worst, abs(sol(t)[0] - math.cos(t)))
    assert worst < 1e-8


def test_dense_output_exact_for_falling_body():
    # the solution is quadratic in t; DP45 and its interpolant are exact for it (rounding:
    # 1e-14 relative to the height's magnitude, at least 1e-12 m)
    g = 9.80665
    solver = it.DormandPrince45(lambda t, y: [y[1], -g], 0.0, [100.0, 5.0], 1e-6, 1e-9)
    for _ in range(5):
        solver.step()
        sol = solver.dense_output()
        for k in range(11):
            t = solver.t_old + (solver.t - solver.t_old) * k / 10.0
            exact = 100.0 + 5.0 * t - 0.5 * g * t * t
            assert abs(sol(t)[0] - exact) < max(1e-12, 1e-14 * abs(exact))


def _falling(g=9.80665):
    return lambda t, y: [y[1], -g]


def test_event_ground_hit_located_to_1e9_s():
    # h(t) = h0 + v0 t - g t^2 / 2 = 0 analytically; Brent on the interpolant to EVENT_XTOL
    g, h0, v0 = 9.80665, 100.0, 20.0
    t_hit = (v0 + math.sqrt(v0 * v0 + 2 * g * h0)) / g

    def ground(t, y):
        return y[0]
    ground.terminal = True
    ground.direction = -1

    def apex(t, y):
        return y[1]
    apex.direction = -1
    res = it.solve(_falling(g), (0.0, 100.0), [h0, v0], rtol=1e-6, atol=1e-9,
                   events=[ground, apex])
    assert res.status == 1
    assert len(res.t_events[0]) == 1
    assert abs(res.t_events[0][0] - t_hit) < 1e-9
    assert abs(res.t_events[1][0] - v0 / g) < 1e-9
    assert res.t[-1] == res.t_events[0][0]          # terminal: stops at the event
    assert abs(res.y[-1][0]) < 1e-8
    assert res.y_events[0][0][0] <= 0.0             # far side of the crossing


@pytest.mark.parametrize('direction,count', [(0, 6), (1, 3), (-1, 3)])
def test_event_direction_filter(direction, count):
    # cos t has zeros at pi/2 + k pi; within (0, 6 pi) there are 6: 3 falling, 3 rising
    def zero(t, y):
        return y[0]
    zero.direction = direction
    res = it.solve(oscillator, (0.0, 6 * math.pi), [1.0, 0.0], rtol=1e-9, atol=1e-12,
                   events=[zero])
    times = res.t_events[0]
    assert len(times) == count
    expected = [math.pi / 2 + k * math.pi for k in range(6)]
    if direction == -1:
        expected = expected[0::2]
    elif direction == 1:
        expected = expected[1::2]
    assert all(abs(a - b) < 1e-8 for a, b in zip(times, expected))   # solution error 1e-9


def test_find_events_far_side_and_restart_does_not_refire():
    def g(t, y):
        return y[0] - 50.0
    solver = it.DormandPrince45(_falling(), 0.0, [100.0, 0.0], 1e-6, 1e-9)
    g_old = g(solver.t, solver.y)
    while True:
        solver.step()
        g_new = g(solver.t, solver.y)
        found = it.find_events([g], solver.dense_output(), solver.t_old, solver.t,
                               [g_old], [g_new])
        g_old = g_new
        if found:
            break
    (index, t_event), = found
    assert index == 0
    assert abs(t_event - math.sqrt(2 * 50.0 / 9.80665)) < 1e-9
    y_event = solver.dense_output()(t_event)
    assert g(t_event, y_event) <= 0.0
    solver.restart(t_event, y_event)
    g_old = g(solver.t, solver.y)
    for _ in range(5):
        solver.step()
        g_new = g(solver.t, solver.y)
        assert not it.find_events([g], solver.dense_output(), solver.t_old, solver.t,
                                  [g_old], [g_new])
        g_old = g_new


def test_t_eval_and_max_step_and_t_bound():
    res = it.solve(oscillator, (0.0, 5.0), [1.0, 0.0], rtol=1e-10, atol=1e-12,
                   t_eval=[0.0, 0.25, 1.0, 4.999, 5.0], max_step=0.1)
    assert res.t == [0.0, 0.25, 1.0, 4.999, 5.0]
    assert all(abs(y[0] - math.cos(t)) < 1e-9 for t, y in zip(res.t, res.y))
    assert res.nstep >= 50                           # max_step 0.1 over 5 s
    solver = it.DormandPrince45(oscillator, 0.0, [1.0, 0.0], 1e-6, 1e-9, t_bound=0.3)
    while solver.t < 0.3:
        solver.step()
    assert solver.t == 0.3
    with pytest.raises(it.IntegrationError, match='t_bound'):
        solver.step()


def test_max_step_settable_and_restart_for_discontinuity():
    # a thrust-like step in the forcing at t = 1: restart there and match the exact solution
    # of x'' = u (u = 0 then 2): x = (t - 1)^2 for t > 1 (polynomial: exact to 1e-12)
    u = [0.0]
    solver = it.DormandPrince45(lambda t, y: [y[1], u[0]], 0.0, [0.0, 0.0], 1e-8, 1e-10,
                                t_bound=1.0)
    while solver.t < 1.0:
        solver.step()
    u[0] = 2.0
    solver.t_bound = math.inf
    solver.restart(1.0, solver.y)
    solver.max_step = 0.01
    while solver.t < 1.5:
        h = solver.step()
        assert h <= 0.01 + 1e-15
    assert abs(solver.y[0] - (solver.t - 1.0) ** 2) < 1e-12
    with pytest.raises(ValueError, match='max_step'):
        solver.max_step = 0.0


def test_nan_derivative_raises_clear_error():
    def bad(t, y):
        return [math.nan if t > 0.5 else 1.0]
    solver = it.DormandPrince45(bad, 0.0, [0.0], 1e-6, 1e-9, first_step=0.1)
    with pytest.raises(it.IntegrationError, match='step size'):
        for _ in range(100):
            solver.step()


def test_vector_atol_and_bad_tolerances():
    res = it.solve(lotka, (0.0, 1.0), [10.0, 5.0], rtol=1e-6, atol=[1e-9, 1e-6])
    assert res.status == 0
    with pytest.raises(ValueError, match='atol'):
        it.DormandPrince45(lotka, 0.0, [1.0, 1.0], 1e-6, [1e-9])
    with pytest.raises(ValueError, match='rtol'):
        it.DormandPrince45(lotka, 0.0, [1.0, 1.0], 0.0, 1e-9)
    with pytest.raises(ValueError, match='forward'):
        it.solve(lotka, (1.0, 0.0), [1.0, 1.0])


def test_derivative_failing_at_a_trial_point_rejects_and_shrinks_the_step():
    # y' = -y, y(0) = 1, with a derivative defined only for y >= 0 (as the atmosphere is only
    # defined above -1000 km): the first trial step of 10 s puts stage 2 at y = -1. The step
    # must be rejected and shrunk, not end the integration; the result is still exp(-t)
    # (rtol 1e-8: global error well under 1e-6 relative over 5 time constants).
    def decay(t, y):
        if y[0] < 0.0:
            raise ValueError(f'y = {y[0]!r} outside the domain')
        return [-y[0]]
    solver = it.DormandPrince45(decay, 0.0, [1.0], 1e-8, 1e-12, first_step=10.0)
    solver.t_bound = 5.0
    while solver.t < 5.0:
        solver.step()
    assert solver.nreject >= 1
    assert solver.y[0] == pytest.approx(math.exp(-5.0), rel=1e-6)


def test_derivative_failing_everywhere_ahead_names_the_failure():
    def wall(t, y):
        if t > 0.5:
            raise ValueError('beyond the wall')
        return [1.0]
    solver = it.DormandPrince45(wall, 0.0, [0.0], 1e-6, 1e-9, first_step=0.1)
    with pytest.raises(it.IntegrationError, match='step size.*beyond the wall'):
        for _ in range(100):
            solver.step()
