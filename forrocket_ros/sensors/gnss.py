"""
GNSS receiver model: antenna position and velocity at the fix rate, latency, CoCom limits.

Each epoch (``k / rate`` [s]) the receiver measures the antenna, at ``lever_arm`` [m] (body
FRD) from the CG: position ``r_ecef + C^EN (C^NB r + e)`` and velocity
``v_ned + C^NB (omega x r) + e_v`` with per-axis errors e (north, east: ``horizontal_sigma``;
down: ``vertical_sigma``; velocity: ``velocity_sigma``), white or first-order Gauss-Markov
(``*_correlation_time`` > 0). The sample is released ``latency`` [s] later
(``t_available = t + latency``).

Export (CoCom) limits: no fix while the true 3D antenna speed (relative to the Earth)
exceeds ``speed_limit`` [m/s] or its height exceeds ``altitude_limit`` [m] (``limit_logic``
'or'; 'and' needs both). After the limits clear, the first fix is the first epoch at least
``reacquisition_time`` [s] after the first epoch at which they were clear. Without a fix the
position, velocity and accuracy fields are NaN, the covariance is all zeros (ROS: unknown)
and ``satellites`` 0. With a fix the covariance is diagonal in ENU [m^2]
(NavSatFix DIAGONAL_KNOWN).
"""
from collections import deque
import math

from forrocket_ros.core.frames import cross, dcm_ned_ecef, ecef_to_llh, mat_t_vec
from forrocket_ros.sensors.noise import gauss_markov_step, NormalBlocks, Schedule, TIME_EPS
from forrocket_ros.sensors.samples import GnssSample

_NAN = float('nan')
_NAN3 = (_NAN, _NAN, _NAN)
_NO_COVARIANCE = (0.0,) * 9
_RAD_TO_DEG = 180.0 / math.pi


class Gnss:
    """GNSS receiver measured at ``config.rate`` [Hz], released after ``config.latency``."""

    def __init__(self, config, rng, t0=0.0):
        """Build from a ``GnssConfig`` and a numpy Generator (the only randomness)."""
        self.config = config
        self._rng = rng
        sh = config.horizontal_sigma
        sv = config.vertical_sigma
        self._sigmas = (sh, sh, sv)
        self._covariance = (sh * sh, 0.0, 0.0, 0.0, sh * sh, 0.0, 0.0, 0.0, sv * sv)
        self.reset(t0)

    def reset(self, t0=0.0):
        """Start a new run at ``t0`` [s]: in fix, no pending output, errors restarted."""
        self._noise = NormalBlocks(self._rng, 6)
        self._schedule = Schedule(self.config.rate, t0)
        self._pending = deque()
        self._t_last = None
        self._pos_err = [0.0, 0.0, 0.0]
        self._vel_err = [0.0, 0.0, 0.0]
        self._lost = False
        self._clear_since = None

    @property
    def next_time(self):
        """Return the next measurement epoch [s]."""
        return self._schedule.next_time

    @property
    def next_release(self):
        """Return the earliest ``t_available`` [s] of a measured, unreleased sample (or inf)."""
        return self._pending[0].t_available if self._pending else math.inf

    def due(self, t):
        """Return True if a measurement is due at ``t`` [s]."""
        return self._schedule.due(t)

    def _limits_exceeded(self, speed, height):
        cfg = self.config
        fast = speed > cfg.speed_limit
        high = height > cfg.altitude_limit
        return (fast and high) if cfg.limit_logic == 'and' else (fast or high)

    def _update_fix(self, t, exceeded):
        """Advance the fix state machine at epoch ``t`` [s]; return True when in fix."""
        if exceeded:
            self._lost = True
            self._clear_since = None
        elif self._lost:
            if self._clear_since is None:
                self._clear_since = t
            if t - self._clear_since >= self.config.reacquisition_time - TIME_EPS:
                self._lost = False
                self._clear_since = None
        return not self._lost

    def _step_errors(self, dt, n):
        """Propagate the position [m, NED] and velocity [m/s, NED] errors by ``dt`` [s]."""
        cfg = self.config
        first = self._t_last is None
        for err, sigmas, tau, j in ((self._pos_err, self._sigmas,
                                     cfg.position_correlation_time, 0),
                                    (self._vel_err, (cfg.velocity_sigma,) * 3,
                                     cfg.velocity_correlation_time, 3)):
            for i in range(3):
                if first:
                    phi, q = 0.0, sigmas[i]    # stationary start
                else:
                    phi, q = gauss_markov_step(dt, tau, sigmas[i])
                err[i] = phi * err[i] + q * n[j + i]

    def measure(self, truth):
        """Measure at ``truth.t`` (queued until ``t_available``); advance the schedule."""
        cfg = self.config
        t = truth.t
        n = self._noise.row()
        self._step_errors(0.0 if self._t_last is None else max(0.0, t - self._t_last), n)
        self._t_last = t
        self._schedule.advance(t)
        c_bn = truth.dcm_bn
        r = cfg.lever_arm
        lever_ned = mat_t_vec(c_bn, r)
        rot_ned = mat_t_vec(c_bn, cross(truth.omega_b, r))
        v = truth.v_ned
        v_ant = (v[0] + rot_ned[0], v[1] + rot_ned[1], v[2] + rot_ned[2])
        speed = math.sqrt(v_ant[0] ** 2 + v_ant[1] ** 2 + v_ant[2] ** 2)
        height = truth.height - lever_ned[2]
        t_available = t + cfg.latency
        if not self._update_fix(t, self._limits_exceeded(speed, height)):
            sample = GnssSample(t, t_available, False, _NAN, _NAN, _NAN, _NAN3, _NAN, _NAN,
                                _NAN, 0, _NO_COVARIANCE)
        else:
            e = self._pos_err
            d = (lever_ned[0] + e[0], lever_ned[1] + e[1], lever_ned[2] + e[2])
            off = mat_t_vec(dcm_ned_ecef(truth.lat, truth.lon), d)
            x0, y0, z0 = truth.r_ecef
            lat, lon, h = ecef_to_llh(x0 + off[0], y0 + off[1], z0 + off[2])
            ev = self._vel_err
            sample = GnssSample(
                t, t_available, True, lat * _RAD_TO_DEG, lon * _RAD_TO_DEG, h,
                (v_ant[0] + ev[0], v_ant[1] + ev[1], v_ant[2] + ev[2]),
                cfg.horizontal_sigma, cfg.vertical_sigma, cfg.velocity_sigma,
                cfg.satellites, self._covariance)
        self._pending.append(sample)

    def release(self, t):
        """Return the queued samples whose ``t_available`` is at or before ``t`` [s]."""
        out = []
        pending = self._pending
        while pending and pending[0].t_available <= t + TIME_EPS:
            out.append(pending.popleft())
        return out
