"""
Magnetometer model: the local Earth field rotated into the sensor frame, bias and noise.

``m = Q(clip(C^BN B_ned + b_hard + w))`` per axis, with ``B_ned`` the configured field
[T] (north, east, down), ``C^BN = Truth.dcm_bn``, ``b_hard`` the hard-iron bias (fixed part
plus a part drawn once per run) [T], w white noise [T], Q the output step.
"""
from forrocket_ros.sensors.noise import clip, NormalBlocks, quantise, Schedule
from forrocket_ros.sensors.samples import MagSample


class Magnetometer:
    """Three-axis magnetometer sampled at ``config.rate`` [Hz] from ``Truth`` values."""

    def __init__(self, config, rng, t0=0.0):
        """Build from a ``MagConfig`` and a numpy Generator (the only randomness)."""
        self.config = config
        self._rng = rng
        self.reset(t0)

    def reset(self, t0=0.0):
        """Start a new run at ``t0`` [s]: draw the hard-iron bias, restart the schedule."""
        cfg = self.config
        once = self._rng.standard_normal(3).tolist()
        self._bias = tuple(cfg.hard_iron[i] + cfg.hard_iron_sigma * once[i] for i in range(3))
        self._noise = NormalBlocks(self._rng, 3)
        self._schedule = Schedule(cfg.rate, t0)

    @property
    def next_time(self):
        """Return the next sample instant [s]."""
        return self._schedule.next_time

    def due(self, t):
        """Return True if a sample is due at ``t`` [s]."""
        return self._schedule.due(t)

    def sample(self, truth):
        """Return the ``MagSample`` taken at ``truth.t`` and advance the schedule."""
        cfg = self.config
        f = cfg.field_ned
        n = self._noise.row()
        out = []
        for i, row in enumerate(truth.dcm_bn):
            y = row[0] * f[0] + row[1] * f[1] + row[2] * f[2] + self._bias[i] + cfg.noise * n[i]
            out.append(clip(quantise(y, cfg.resolution), cfg.full_scale))
        self._schedule.advance(truth.t)
        return MagSample(truth.t, tuple(out))
