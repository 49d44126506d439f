"""
Benchmark: Dormand-Prince steps and derivative evaluations per second on a 14-element state.

The state is a representative 6-DoF one: ECI position (3), velocity (3), quaternion (4), body
rates (3), propellant mass (1). The derivative does what the flight model does per call:
central gravity, quaternion -> DCM, the standard atmosphere, a drag-like force and moment,
quaternion kinematics. Compares the package's pure-Python rk_step with the same algorithm on
numpy arrays (the numpy version of the derivative converts at its boundary). Prints figures;
asserts nothing. Run: .venv/bin/python bench/bench_integrator.py
"""
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from forrocket_ros.constants import A, GM  # noqa: E402
from forrocket_ros.core import frames as fr  # noqa: E402  (run from a source checkout)
from forrocket_ros.core import integrator as it  # noqa: E402
from forrocket_ros.core.atmosphere import us1976  # noqa: E402
import numpy as np  # noqa: E402

INERTIA = (0.05, 2.0, 2.0)


def derivative(t, y):
    """Return dy/dt for the 14-element state (plain floats)."""
    r = (y[0], y[1], y[2])
    v = (y[3], y[4], y[5])
    q = (y[6], y[7], y[8], y[9])
    w = (y[10], y[11], y[12])
    rn = fr.norm(r)
    g = -GM / (rn * rn * rn)
    c_bi = fr.quat_to_dcm(q)
    atm = us1976(rn - A)
    v_b = fr.mat_vec(c_bi, v)
    speed = fr.norm(v_b) + 1e-9
    qd = 0.5 * atm.density * speed * speed
    drag_b = (-qd * 0.01 * 0.4, -qd * 0.01 * 3.0 * v_b[1] / speed,
              -qd * 0.01 * 3.0 * v_b[2] / speed)
    mass = 10.0 + y[13]
    f_i = fr.mat_t_vec(c_bi, drag_b)
    moment = (0.0, drag_b[2] * 0.1, -drag_b[1] * 0.1)
    iw = (INERTIA[0] * w[0], INERTIA[1] * w[1], INERTIA[2] * w[2])
    gyro = fr.cross(w, iw)
    dq = fr.quat_rate(q, w)
    return [v[0], v[1], v[2],
            g * r[0] + f_i[0] / mass, g * r[1] + f_i[1] / mass, g * r[2] + f_i[2] / mass,
            dq[0], dq[1], dq[2], dq[3],
            (moment[0] - gyro[0]) / INERTIA[0], (moment[1] - gyro[1]) / INERTIA[1],
            (moment[2] - gyro[2]) / INERTIA[2], -0.5]


def derivative_np(t, y):
    """Return the same derivative as a numpy array (for the numpy stepper)."""
    return np.array(derivative(t, y.tolist()))


_A_NP = [np.array(row) for row in it.A]
_B_NP = np.array(it.B[:6])
_E_NP = np.array(it.E)


def rk_step_np(fun, t, y, f, h):
    """Dormand-Prince step on numpy arrays (same tableau), for comparison only."""
    k = np.empty((7, y.size))
    k[0] = f
    for s in range(1, 6):
        k[s] = fun(t + it.C[s] * h, y + h * (_A_NP[s] @ k[:s]))
    y_new = y + h * (_B_NP @ k[:6])
    k[6] = fun(t + h, y_new)
    return y_new, k[6], h * (_E_NP @ k), k


def initial_state():
    """Return a state 10 km up, 300 m/s, pitched up, slowly rolling."""
    r = fr.llh_to_ecef(0.6, 2.4, 10000.0)
    v = (200.0, 150.0, 150.0)
    q = fr.dcm_to_quat(fr.euler321_to_dcm(0.3, 1.2, 0.0))
    return list(r) + list(v) + list(q) + [1.0, 0.01, -0.02, 2.0]


def rate(fn, seconds=1.0):
    """Call fn repeatedly for about `seconds`; return calls per second."""
    n = 0
    start = time.perf_counter()
    while True:
        for _ in range(50):
            fn()
        n += 50
        elapsed = time.perf_counter() - start
        if elapsed > seconds:
            return n / elapsed


def main():
    """Print the figures."""
    y = initial_state()
    f = derivative(0.0, y)
    h = 1e-3
    y_np = np.array(y)
    f_np = np.array(f)
    deriv = rate(lambda: derivative(0.0, y))
    deriv_np = rate(lambda: derivative_np(0.0, y_np))
    step = rate(lambda: it.rk_step(derivative, 0.0, y, f, h))
    step_np = rate(lambda: rk_step_np(derivative_np, 0.0, y_np, f_np, h))
    counter = [0]

    def trivial(t, yy):
        counter[0] += 1
        return yy
    overhead = rate(lambda: it.rk_step(trivial, 0.0, y, y, h))
    overhead_np = rate(lambda: rk_step_np(lambda t, yy: yy, 0.0, y_np, y_np, h))
    solver = it.DormandPrince45(derivative, 0.0, y, rtol=1e-8, atol=1e-9, max_step=1e-3)
    solver.step()
    sol = solver.dense_output()
    dense = rate(lambda: solver.dense_output())
    interp = rate(lambda: sol(solver.t_old + 0.5e-3))
    print('state size 14 (r, v, q, omega, m)')
    print(f'derivative evaluations/s        plain lists: {deriv:10.0f}   numpy array in/out: '
          f'{deriv_np:10.0f}')
    print(f'rk_step calls/s (6 evals each)  plain lists: {step:10.0f}   numpy: {step_np:10.0f}')
    print(f'  -> derivative evals/s in steps plain lists: {6 * step:10.0f}   numpy: '
          f'{6 * step_np:10.0f}')
    print(f'rk_step arithmetic only (trivial fun) plain: {overhead:10.0f}/s   numpy: '
          f'{overhead_np:10.0f}/s')
    print(f'dense_output() builds/s: {dense:10.0f}   interpolant evaluations/s: {interp:10.0f}')
    print(f'real-time margin at 1 kHz fixed 1 ms steps: {step / 1000.0:.1f}x')
    assert math.isfinite(step)


if __name__ == '__main__':
    main()
