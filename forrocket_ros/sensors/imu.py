"""
IMU model: specific force and angular rate at the mounting point, with MEMS errors.

At the IMU, offset ``r`` [m] (body FRD) from the CG, the specific force is

    a = f_cg + omega_dot x r + omega x (omega x r)

(gravity acts equally on every point of the vehicle, so only the kinematic terms differ),
``f_cg = Truth.specific_force_b`` [m/s^2] (REP 145 semantics: at rest nose up the nose axis
reads +g) and the gyro sees ``Truth.omega_b`` [rad/s], the same everywhere on a rigid body.
Each axis then gets scale factor, turn-on bias, Gauss-Markov bias, bias random walk and
white noise, is quantised to the LSB and clipped at the full scale (see ``TriadConfig``).

Touchdown. The flight model stops the vehicle at the ground instantly; a real airframe takes
the velocity change over the ground's and the structure's give. ``impact(t0, dv_b)`` adds a
half-sine specific-force pulse ``dv_b pi / (2 T) sin(pi (t - t0) / T)`` for t0 <= t < t0 + T
(T = ``impact_duration``), whose integral over T is ``dv_b`` [m/s, FRD]: the accelerometer
(and an autopilot integrating it) feels exactly the velocity change the truth made.
"""
import math

from forrocket_ros.sensors.noise import gauss_markov_step, NormalBlocks, Schedule
from forrocket_ros.sensors.samples import ImuSample

# Deviates per IMU sample: accelerometer then gyro, each (white x3, Gauss-Markov x3,
# random walk x3); once per run: per triad (turn-on bias x3, scale factor x3, initial
# Gauss-Markov bias x3).
_ROW = 18
_ONCE = 18


class _Triad:
    """State and error parameters of one three-axis part (see ``config.TriadConfig``)."""

    __slots__ = ('white', 'tau', 'bias_sigma', 'rw_density', 'limit', 'lsb', 'b0', 'gain',
                 'gm', 'rw', 'phi', 'q', 'rwq')

    def __init__(self, cfg, rate, once):
        """Set up from ``cfg`` at ``rate`` [Hz]; ``once``: 9 N(0,1) deviates for this run."""
        self.white = cfg.noise_density * math.sqrt(rate)   # per-sample sigma [u]
        self.tau = cfg.bias_correlation_time
        self.bias_sigma = cfg.bias_sigma
        self.rw_density = cfg.random_walk
        self.limit = cfg.full_scale
        self.lsb = cfg.resolution
        s = cfg.turn_on_bias_sigma
        self.b0 = [cfg.turn_on_bias[i] + s * once[i] for i in range(3)]
        s = cfg.scale_factor_sigma
        self.gain = [1.0 + cfg.scale_factor[i] + s * once[3 + i] for i in range(3)]
        # the Gauss-Markov bias starts from its stationary distribution
        self.gm = [cfg.bias_sigma * once[6 + i] for i in range(3)]
        self.rw = [0.0, 0.0, 0.0]
        self.set_dt(0.0)

    def set_dt(self, dt):
        """Precompute the bias propagation over ``dt`` [s]."""
        self.phi, self.q = gauss_markov_step(dt, self.tau, self.bias_sigma)
        if dt == 0.0:
            self.phi, self.q = 1.0, 0.0
        self.rwq = self.rw_density * math.sqrt(dt)

    def measure(self, x, n, j):
        """Return (reading (3 floats), saturated) for the true vector x; n[j:j+9] deviates."""
        gm = self.gm
        rw = self.rw
        phi = self.phi
        q = self.q
        rwq = self.rwq
        white = self.white
        gain = self.gain
        b0 = self.b0
        # per axis i: Gauss-Markov bias, random walk, then the reading (unrolled; the same
        # operations in the same order as one loop over the axes)
        g0 = gm[0] = phi * gm[0] + q * n[j + 3]
        g1 = gm[1] = phi * gm[1] + q * n[j + 4]
        g2 = gm[2] = phi * gm[2] + q * n[j + 5]
        r0 = rw[0] = rw[0] + rwq * n[j + 6]
        r1 = rw[1] = rw[1] + rwq * n[j + 7]
        r2 = rw[2] = rw[2] + rwq * n[j + 8]
        y0 = gain[0] * x[0] + b0[0] + g0 + r0 + white * n[j]
        y1 = gain[1] * x[1] + b0[1] + g1 + r1 + white * n[j + 1]
        y2 = gain[2] * x[2] + b0[2] + g2 + r2 + white * n[j + 2]
        lsb = self.lsb
        if lsb > 0.0:
            y0 = round(y0 / lsb) * lsb
            y1 = round(y1 / lsb) * lsb
            y2 = round(y2 / lsb) * lsb
        lim = self.limit
        if -lim < y0 < lim and -lim < y1 < lim and -lim < y2 < lim:
            return (y0, y1, y2), False
        out = [y0, y1, y2]
        saturated = False
        for i in range(3):
            y = out[i]
            if y >= lim:
                out[i] = lim
                saturated = True
            elif y <= -lim:
                out[i] = -lim
                saturated = True
        return tuple(out), saturated


class Imu:
    """Accelerometer + gyro sampled at ``config.rate`` [Hz] from ``Truth`` values."""

    def __init__(self, config, rng, t0=0.0):
        """Build from an ``ImuConfig`` and a numpy Generator (the only randomness)."""
        self.config = config
        self._rng = rng
        self.reset(t0)

    def reset(self, t0=0.0):
        """Start a new run at ``t0`` [s]: draw turn-on errors and restart the schedule."""
        cfg = self.config
        once = self._rng.standard_normal(_ONCE).tolist()
        self._accel = _Triad(cfg.accel, cfg.rate, once[0:9])
        self._gyro = _Triad(cfg.gyro, cfg.rate, once[9:18])
        self._noise = NormalBlocks(self._rng, _ROW)
        self._schedule = Schedule(cfg.rate, t0)
        self._t_last = None
        self._dt = 0.0
        r = cfg.lever_arm
        self._lever = None if r == (0.0, 0.0, 0.0) else r
        self._impact = None       # (t0 [s], t1 [s], amplitude FRD [m/s^2]) of a touchdown

    def impact(self, t0, dv_b):
        """
        Feel a touchdown at ``t0`` [s]: velocity change ``dv_b`` [m/s, body FRD] over T.

        T = ``impact_duration`` [s]; 0 (or a zero ``dv_b``) adds nothing.
        """
        duration = self.config.impact_duration
        if not duration > 0.0 or not any(dv_b):
            return
        k = math.pi / (2.0 * duration)
        self._impact = (t0, t0 + duration, (dv_b[0] * k, dv_b[1] * k, dv_b[2] * k))

    def _impact_force(self, t, f):
        """Return ``f`` [m/s^2] plus the touchdown pulse at ``t`` [s] (drops it once over)."""
        t0, t1, amp = self._impact
        if t >= t1:
            self._impact = None
            return f
        if t < t0:
            return f
        s = math.sin(math.pi * (t - t0) / (t1 - t0))
        return (f[0] + amp[0] * s, f[1] + amp[1] * s, f[2] + amp[2] * s)

    @property
    def next_time(self):
        """Return the next sample instant [s]."""
        return self._schedule.next_time

    def due(self, t):
        """Return True if a sample is due at ``t`` [s]."""
        return self._schedule.due(t)

    def specific_force(self, truth):
        """Return the true specific force at the IMU, body FRD [m/s^2] (no sensor errors)."""
        f = truth.specific_force_b
        r = self._lever
        if r is None:
            return f
        wx, wy, wz = truth.omega_b
        ax, ay, az = truth.omega_dot_b
        rx, ry, rz = r
        # omega x r
        cx = wy * rz - wz * ry
        cy = wz * rx - wx * rz
        cz = wx * ry - wy * rx
        # f + omega_dot x r + omega x (omega x r)
        return (f[0] + (ay * rz - az * ry) + (wy * cz - wz * cy),
                f[1] + (az * rx - ax * rz) + (wz * cx - wx * cz),
                f[2] + (ax * ry - ay * rx) + (wx * cy - wy * cx))

    def sample(self, truth):
        """Return the ``ImuSample`` taken at ``truth.t`` and advance the schedule."""
        t = truth.t
        dt = 0.0 if self._t_last is None else max(0.0, t - self._t_last)
        if abs(dt - self._dt) > 1e-12:
            self._dt = dt
            self._accel.set_dt(dt)
            self._gyro.set_dt(dt)
        n = self._noise.row()
        f = truth.specific_force_b if self._lever is None else self.specific_force(truth)
        if self._impact is not None:
            f = self._impact_force(t, f)
        accel, accel_sat = self._accel.measure(f, n, 0)
        gyro, gyro_sat = self._gyro.measure(truth.omega_b, n, 9)
        self._t_last = t
        self._schedule.advance(t)
        return ImuSample(t, accel, gyro, accel_sat, gyro_sat, self.config.temperature)
