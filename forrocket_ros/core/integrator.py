"""
Dormand-Prince 5(4) adaptive Runge-Kutta integrator with dense output and event location.

Modelled on the structure of scipy's ``integrate/_ivp/rk.py`` (tableau as constants, FSAL,
the same step-size control and initial-step heuristic, a 4th-order continuous extension), but
written for small states in pure Python: the state ``y`` and the derivative ``f`` are lists of
floats, and ``fun(t, y)`` must return a sequence of floats of the same length.

Step control (Hairer, Norsett & Wanner, "Solving ODEs I", II.4): the local error estimate
``err = h sum_i E_i k_i`` (5th minus embedded 4th order solution) is measured as
``||err / (atol + rtol max(|y|, |y_new|))||_RMS``; a step is accepted when that norm is <= 1
and the next step is scaled by ``SAFETY norm^(-1/(ERROR_ESTIMATOR_ORDER + 1))`` clamped to
``[MIN_FACTOR, MAX_FACTOR]`` (never grown right after a rejection). The step never exceeds
``max_step`` nor crosses ``t_bound``. Integration runs forward in time only. Times in seconds
(or whatever unit ``fun`` uses).

Events are callables ``g(t, y) -> float`` with optional attributes ``terminal`` (bool,
default False) and ``direction`` (-1, 0, +1; default 0: both). A crossing in (t_old, t_new]
is located by Brent's method on the step's interpolant to ``EVENT_XTOL``.
"""
from dataclasses import dataclass, field
import math

from forrocket_ros.errors import ForRocketError

# ------------------------------------------------------------------ tableau (Dormand & Prince)
C = (0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0)
A = (
    (),
    (1.0 / 5.0,),
    (3.0 / 40.0, 9.0 / 40.0),
    (44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0),
    (19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0),
    (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0),
    (35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0),
)
B = (35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0)
B4 = (5179.0 / 57600.0, 0.0, 7571.0 / 16695.0, 393.0 / 640.0, -92097.0 / 339200.0,
      187.0 / 2100.0, 1.0 / 40.0)
# E = B - B4 (5th minus 4th order weights), exact rationals
E = (71.0 / 57600.0, 0.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0, 22.0 / 525.0,
     -1.0 / 40.0)
# Dense output (Dormand & Prince / Shampine continuous extension, 4th order): with
# x = (t - t_old) / h, y(t) = y_old + h sum_j K_j sum_m P[j][m] x^(m+1).
P = (
    (1.0, -8048581381.0 / 2820520608.0, 8663915743.0 / 2820520608.0,
     -12715105075.0 / 11282082432.0),
    (0.0, 0.0, 0.0, 0.0),
    (0.0, 131558114200.0 / 32700410799.0, -68118460800.0 / 10900136933.0,
     87487479700.0 / 32700410799.0),
    (0.0, -1754552775.0 / 470086768.0, 14199869525.0 / 1410260304.0,
     -10690763975.0 / 1880347072.0),
    (0.0, 127303824393.0 / 49829197408.0, -318862633887.0 / 49829197408.0,
     701980252875.0 / 199316789632.0),
    (0.0, -282668133.0 / 205662961.0, 2019193451.0 / 616988883.0,
     -1453857185.0 / 822651844.0),
    (0.0, 40617522.0 / 29380423.0, -110615467.0 / 29380423.0, 69997945.0 / 29380423.0),
)
N_STAGES = 6                  # stages per step besides the FSAL one (k7 = f at the new point)
ORDER = 5                     # order of the propagated solution
ERROR_ESTIMATOR_ORDER = 4     # order of the embedded solution
SAFETY = 0.9                  # safety factor on the optimal step
MIN_FACTOR = 0.2              # smallest step reduction per step
MAX_FACTOR = 10.0             # largest step growth per step
EVENT_XTOL = 1e-10            # absolute time tolerance of event location [s]
_ERROR_EXPONENT = -1.0 / (ERROR_ESTIMATOR_ORDER + 1)
# a derivative that raises one of these at a trial point rejects the step (shrunk by
# MIN_FACTOR) instead of ending the integration; only at the minimum step size is it an error
DERIVATIVE_ERRORS = (ForRocketError, ValueError, ArithmeticError)

(_A21,), (_A31, _A32), (_A41, _A42, _A43), (_A51, _A52, _A53, _A54), \
    (_A61, _A62, _A63, _A64, _A65), (_A71, _A72, _A73, _A74, _A75, _A76) = A[1:]
_E1, _, _E3, _E4, _E5, _E6, _E7 = E


class IntegrationError(ForRocketError, RuntimeError):
    """The integrator cannot continue (step size underflow, non-finite derivative)."""


def rk_step(fun, t, y, f, h):
    """
    Take one Dormand-Prince step of size h from (t, y) with f = fun(t, y).

    Returns ``(y_new, f_new, error, K)``: the 5th-order solution at t + h (list), the
    derivative there (FSAL: the 7th stage), the local error estimate vector (5th minus 4th
    order, list) and the 7 stage derivatives K (for the dense output). Calls fun 6 times.
    """
    k1 = f
    k2 = fun(t + C[1] * h, [yi + h * _A21 * a for yi, a in zip(y, k1)])
    b31 = h * _A31
    b32 = h * _A32
    k3 = fun(t + C[2] * h, [yi + b31 * a + b32 * b for yi, a, b in zip(y, k1, k2)])
    b41 = h * _A41
    b42 = h * _A42
    b43 = h * _A43
    k4 = fun(t + C[3] * h,
             [yi + b41 * a + b42 * b + b43 * c for yi, a, b, c in zip(y, k1, k2, k3)])
    b51 = h * _A51
    b52 = h * _A52
    b53 = h * _A53
    b54 = h * _A54
    k5 = fun(t + C[4] * h,
             [yi + b51 * a + b52 * b + b53 * c + b54 * d
              for yi, a, b, c, d in zip(y, k1, k2, k3, k4)])
    b61 = h * _A61
    b62 = h * _A62
    b63 = h * _A63
    b64 = h * _A64
    b65 = h * _A65
    k6 = fun(t + h,
             [yi + b61 * a + b62 * b + b63 * c + b64 * d + b65 * e
              for yi, a, b, c, d, e in zip(y, k1, k2, k3, k4, k5)])
    b71 = h * _A71
    b73 = h * _A73
    b74 = h * _A74
    b75 = h * _A75
    b76 = h * _A76
    y_new = [yi + b71 * a + b73 * c + b74 * d + b75 * e + b76 * g
             for yi, a, c, d, e, g in zip(y, k1, k3, k4, k5, k6)]
    k7 = fun(t + h, y_new)
    e1 = h * _E1
    e3 = h * _E3
    e4 = h * _E4
    e5 = h * _E5
    e6 = h * _E6
    e7 = h * _E7
    error = [e1 * a + e3 * c + e4 * d + e5 * e + e6 * g + e7 * k
             for a, c, d, e, g, k in zip(k1, k3, k4, k5, k6, k7)]
    return y_new, k7, error, (k1, k2, k3, k4, k5, k6, k7)


def dense_coefficients(K):
    """Return Q (one 4-tuple per state component) = K^T P for DenseOutput from rk_step's K."""
    (_, p01, p02, p03), _, (_, p21, p22, p23), (_, p31, p32, p33), (_, p41, p42, p43), \
        (_, p51, p52, p53), (_, p61, p62, p63) = P
    return [(k1,
             p01 * k1 + p21 * k3 + p31 * k4 + p41 * k5 + p51 * k6 + p61 * k7,
             p02 * k1 + p22 * k3 + p32 * k4 + p42 * k5 + p52 * k6 + p62 * k7,
             p03 * k1 + p23 * k3 + p33 * k4 + p43 * k5 + p53 * k6 + p63 * k7)
            for k1, _k2, k3, k4, k5, k6, k7 in zip(*K)]


class DenseOutput:
    """
    The 4th-order interpolant of one accepted step on [t_old, t_new].

    ``sol(t)`` returns the state (list) at t; accurate inside the step and usable slightly
    outside it (extrapolation).
    """

    __slots__ = ('t_old', 't_new', 'h', 'y_old', 'Q')

    def __init__(self, t_old, t_new, y_old, Q):
        """Store the step bounds [s], the state at t_old and Q from dense_coefficients."""
        self.t_old = t_old
        self.t_new = t_new
        self.h = t_new - t_old
        self.y_old = list(y_old)
        self.Q = Q

    def __call__(self, t):
        """Return the interpolated state (list of floats) at time t [s]."""
        h = self.h
        x = (t - self.t_old) / h
        return [yi + h * x * (q0 + x * (q1 + x * (q2 + x * q3)))
                for yi, (q0, q1, q2, q3) in zip(self.y_old, self.Q)]


def _scale(y, y_new, rtol, atol):
    """Per-component error scale atol + rtol max(|y|, |y_new|)."""
    if isinstance(atol, float):
        return [atol + rtol * max(abs(a), abs(b)) for a, b in zip(y, y_new)]
    return [at + rtol * max(abs(a), abs(b)) for a, b, at in zip(y, y_new, atol)]


def rms_norm(v, scale):
    """Return sqrt(mean((v_i / scale_i)^2)) [-]."""
    s = 0.0
    for a, b in zip(v, scale):
        r = a / b
        s += r * r
    return math.sqrt(s / len(v))


class DormandPrince45:
    """
    Adaptive Dormand-Prince 5(4) integrator (forward in time).

    ``fun(t, y) -> sequence`` is the derivative, ``t0`` [s] and ``y0`` the initial condition,
    ``rtol`` [-] and ``atol`` (float, or a sequence with one absolute tolerance per component,
    in the components' units) the error tolerances, ``max_step`` [s] the largest step
    (settable at any time), ``first_step`` [s] the initial step (None: chosen automatically),
    ``t_bound`` [s] a time no step may cross (settable; inf by default).

    Attributes after each ``step()``: ``t``, ``y`` (list), ``f`` (= fun(t, y)), ``t_old``,
    ``y_old``, ``h_abs`` (the next trial step), ``nfev``, ``nstep`` (accepted), ``nreject``.
    """

    def __init__(self, fun, t0, y0, rtol=1e-6, atol=1e-9, max_step=math.inf,
                 first_step=None, t_bound=math.inf):
        """Set up the problem and evaluate fun at the initial point (see the class doc)."""
        if not rtol > 0.0:
            raise ValueError(f'rtol must be > 0, got {rtol!r}')
        self._fun = fun
        self.rtol = float(rtol)
        if isinstance(atol, (int, float)):
            if not atol >= 0.0:
                raise ValueError(f'atol must be >= 0, got {atol!r}')
            self.atol = float(atol)
        else:
            self.atol = [float(a) for a in atol]
            if len(self.atol) != len(y0) or not all(a >= 0.0 for a in self.atol):
                raise ValueError(f'atol must be >= 0 with one value per component: {atol!r}')
        self.h_abs = None
        self.max_step = max_step
        self.t_bound = t_bound
        self.nfev = 0
        self.nstep = 0
        self.nreject = 0
        self.restart(t0, y0, first_step)

    # -- derivative with evaluation count
    def fun(self, t, y):
        """Evaluate the derivative (counted in ``nfev``); returns a list."""
        self.nfev += 1
        return list(self._fun(t, y))

    @property
    def max_step(self):
        """Largest step size [s] (> 0)."""
        return self._max_step

    @max_step.setter
    def max_step(self, value):
        if not value > 0.0:
            raise ValueError(f'max_step must be > 0, got {value!r}')
        self._max_step = value
        if self.h_abs is not None and self.h_abs > value:
            self.h_abs = value

    def restart(self, t, y, first_step=None):
        """
        Start afresh from the state y at time t [s] (after a discontinuity or a command).

        Discards the previous step (``t_old`` becomes None, no dense output until the next
        step), re-evaluates f and chooses a new initial step (or uses ``first_step`` [s]).
        """
        self.t = float(t)
        self.y = [float(v) for v in y]
        self.f = self.fun(self.t, self.y)
        self.t_old = None
        self.y_old = None
        self._K = None
        self._step_rejected = False
        if first_step is None:
            self.h_abs = self.select_initial_step()
        else:
            if not first_step > 0.0:
                raise ValueError(f'first_step must be > 0, got {first_step!r}')
            self.h_abs = min(first_step, self._max_step)

    def select_initial_step(self):
        """
        Return an initial step [s] by Hairer's heuristic (one extra derivative evaluation).

        h0 = 0.01 ||y0|| / ||f0||, then h1 from the estimated second derivative so that the
        local error of an explicit Euler step would be ~0.01; min(100 h0, h1, max_step).
        """
        y0 = self.y
        f0 = self.f
        scale = _scale(y0, y0, self.rtol, self.atol)
        if any(not s > 0.0 for s in scale):
            scale = [s if s > 0.0 else 1e-300 for s in scale]
        d0 = rms_norm(y0, scale)
        d1 = rms_norm(f0, scale)
        h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
        h0 = min(h0, self._max_step)
        y1 = [a + h0 * b for a, b in zip(y0, f0)]
        f1 = self.fun(self.t + h0, y1)
        d2 = rms_norm([a - b for a, b in zip(f1, f0)], scale) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / (ERROR_ESTIMATOR_ORDER + 1))
        return min(100.0 * h0, h1, self._max_step)

    def step(self):
        """
        Advance by one accepted step, retrying smaller ones as needed; return its size [s].

        A trial step whose derivative is not finite, or raises one of ``DERIVATIVE_ERRORS``
        (a trial point outside its domain), is rejected and retried MIN_FACTOR smaller.
        Raises IntegrationError if the step size underflows (e.g. a NaN derivative, or a
        derivative that keeps failing) or if already at ``t_bound``.
        """
        t = self.t
        y = self.y
        f = self.f
        rtol = self.rtol
        atol = self.atol
        min_step = 10.0 * abs(math.nextafter(t, math.inf) - t)
        h_abs = min(self.h_abs, self._max_step)
        if h_abs < min_step:
            h_abs = min_step
        rejected = False
        failure = None
        while True:
            if h_abs < min_step:
                why = f': the derivative failed: {failure}' if failure is not None else ''
                raise IntegrationError(
                    f'step size {h_abs!r} s fell below the minimum {min_step!r} s at t = {t!r} '
                    f'(stiff or non-finite derivative){why}')
            t_new = t + h_abs
            if t_new >= self.t_bound:
                t_new = self.t_bound
                if not t_new > t:
                    raise IntegrationError(f'already at t_bound = {self.t_bound!r}')
            h = t_new - t
            try:
                y_new, f_new, error, K = rk_step(self.fun, t, y, f, h)
            except DERIVATIVE_ERRORS as exc:
                # a trial point outside the derivative's domain (a too-long step left the
                # atmosphere, ...): reject the step and shrink it, as for a non-finite one
                failure = exc
                h_abs = h * MIN_FACTOR
                rejected = True
                self.nreject += 1
                continue
            err = rms_norm(error, _scale(y, y_new, rtol, atol))
            if err < 1.0:
                if err == 0.0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * err ** _ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                self.h_abs = h * factor
                break
            if err != err or not all(-math.inf < v < math.inf for v in y_new):
                factor = MIN_FACTOR
            else:
                factor = max(MIN_FACTOR, SAFETY * err ** _ERROR_EXPONENT)
            h_abs = h * factor
            rejected = True
            self.nreject += 1
        self.t_old = t
        self.y_old = y
        self.t = t_new
        self.y = y_new
        self.f = f_new
        self._K = K
        self.nstep += 1
        return h

    def dense_output(self):
        """Return the DenseOutput of the last accepted step (ValueError before the first)."""
        if self._K is None:
            raise ValueError('no step taken since the start or the last restart')
        return DenseOutput(self.t_old, self.t, self.y_old, dense_coefficients(self._K))


# ------------------------------------------------------------------ events


def _brent(g, a, b, fa, fb, xtol):
    """
    Find a root of g in [a, b] (fa, fb of opposite sign) by Brent's method.

    Returns ``(b, fb, c, fc)``: the best estimate b and the contrapoint c (the root lies
    between them, |b - c| <= 2 tol).
    """
    c, fc = a, fa
    d = e = b - a
    for _ in range(200):
        if (fb > 0.0) == (fc > 0.0) and fb != 0.0:
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 2.0 * 2.220446049250313e-16 * abs(b) + 0.5 * xtol
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            return b, fb, c, fc
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:
                p = 2.0 * m * s
                q = 1.0 - s
            else:
                q = fa / fc
                r = fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0.0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e = d
                d = p / q
            else:
                d = m
                e = m
        else:
            d = m
            e = m
        a, fa = b, fb
        if abs(d) > tol:
            b += d
        else:
            b += tol if m > 0.0 else -tol
        fb = g(b)
    return b, fb, c, fc


def find_events(events, sol, t_old, t_new, g_old, g_new, xtol=EVENT_XTOL):
    """
    Locate the events that occur in the step (t_old, t_new] [s].

    ``events`` are the g(t, y) callables, ``sol`` the step's DenseOutput, ``g_old`` /
    ``g_new`` their values at the step ends. A crossing counts when g goes from < 0 to >= 0
    (direction +1) or from > 0 to <= 0 (direction -1); direction 0 accepts both. Returns
    ``[(index, t_event)]`` sorted by time. Each t_event lies within ``xtol`` [s] of the root
    and on the far side of it (g(t_event, sol(t_event)) has the sign of g_new, or is 0), so
    restarting at t_event does not find the same crossing again.
    """
    found = []
    for i, (ev, a, b) in enumerate(zip(events, g_old, g_new)):
        up = a < 0.0 <= b
        down = a > 0.0 >= b
        direction = getattr(ev, 'direction', 0)
        if not ((up and direction >= 0) or (down and direction <= 0)):
            continue
        if b == 0.0:
            found.append((i, t_new))
            continue

        def g(t, ev=ev):
            return ev(t, sol(t))

        tb, gb, tc, gc = _brent(g, t_old, t_new, a, b, xtol)
        if gb == 0.0 or (gb > 0.0) == (b > 0.0):
            t_event = tb
        else:
            t_event = tc
        found.append((i, t_event))
    found.sort(key=lambda item: item[1])
    return found


# ------------------------------------------------------------------ solve_ivp-like driver


@dataclass
class SolveResult:
    """Result of solve(): like scipy's OdeResult but with states as rows."""

    t: list                                  # output times [s]
    y: list                                  # states at those times (list of lists)
    t_events: list                           # per event: list of event times [s]
    y_events: list                           # per event: list of states at the events
    status: int = 0                          # 0: reached t_end, 1: a terminal event
    message: str = ''
    nfev: int = 0
    nstep: int = 0
    nreject: int = 0
    sols: list = field(default_factory=list, repr=False)   # the steps' DenseOutput objects


def solve(fun, t_span, y0, rtol=1e-6, atol=1e-9, events=(), t_eval=None, max_step=math.inf,
          first_step=None, dense_output=False):
    """
    Integrate y' = fun(t, y) over t_span = (t0, t_end) [s] (forward only), like solve_ivp.

    Output at every accepted step, or at the sorted times ``t_eval`` (by dense output).
    Events as in find_events; a terminal event ends the integration at the event time (the
    last output point is then the event). ``dense_output=True`` keeps every step's
    interpolant in ``result.sols``.
    """
    t0, t_end = float(t_span[0]), float(t_span[1])
    if not t_end > t0:
        raise ValueError(f'solve integrates forward only: t_span = {t_span!r}')
    solver = DormandPrince45(fun, t0, y0, rtol, atol, max_step, first_step, t_bound=t_end)
    events = list(events)
    g_old = [ev(t0, solver.y) for ev in events]
    t_events = [[] for _ in events]
    y_events = [[] for _ in events]
    if t_eval is None:
        ts, ys = [t0], [list(solver.y)]
    else:
        t_eval = [float(t) for t in t_eval]
        if any(b < a for a, b in zip(t_eval, t_eval[1:])):
            raise ValueError('t_eval must be sorted')
        ts, ys = [], []
        j = 0
        while j < len(t_eval) and t_eval[j] <= t0:
            if t_eval[j] == t0:
                ts.append(t0)
                ys.append(list(solver.y))
            j += 1
    result = SolveResult(ts, ys, t_events, y_events)
    status = 0
    while solver.t < t_end:
        solver.step()
        sol = None
        t_stop = solver.t
        if events or t_eval is not None or dense_output:
            sol = solver.dense_output()
        if events:
            g_new = [ev(solver.t, solver.y) for ev in events]
            for i, te in find_events(events, sol, solver.t_old, solver.t, g_old, g_new):
                t_events[i].append(te)
                y_events[i].append(sol(te))
                if getattr(events[i], 'terminal', False):
                    t_stop = te
                    status = 1
                    break
            g_old = g_new
        if dense_output:
            result.sols.append(sol)
        if t_eval is None:
            ts.append(t_stop)
            ys.append(list(solver.y) if t_stop == solver.t else sol(t_stop))
        else:
            while j < len(t_eval) and t_eval[j] <= t_stop:
                ts.append(t_eval[j])
                ys.append(list(solver.y) if t_eval[j] == solver.t else sol(t_eval[j]))
                j += 1
        if status == 1:
            # drop events found later than the terminal one in the same step
            for i in range(len(events)):
                while t_events[i] and t_events[i][-1] > t_stop:
                    t_events[i].pop()
                    y_events[i].pop()
            break
    result.status = status
    result.message = 'A termination event occurred.' if status else 'Reached the end time.'
    result.nfev = solver.nfev
    result.nstep = solver.nstep
    result.nreject = solver.nreject
    return result
