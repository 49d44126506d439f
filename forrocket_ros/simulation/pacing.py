"""
Wall-clock pacing of the simulation: absolute deadlines and lateness statistics.

The pure logic here takes every time as an argument (integer nanoseconds of a monotonic
clock, floats of simulation seconds) so it is testable without a clock; only
:func:`sleep_until` reads one, and only the node (or a benchmark) calls it.

Real-time mode maps simulation time to wall time by one affine relation fixed at an anchor::

    deadline(t_sim) = wall_anchor + (t_sim - sim_anchor) / real_time_factor

With output times on an exact schedule (``t_k = k / rate``, computed from an integer
counter, never accumulated) this is ``deadline_k = t0 + k * period / rtf``: a late tick
never shifts the later ones, so lateness does not accumulate into drift. The anchor moves
only when the real-time factor changes, when the loop has fallen hopelessly behind
(``max_lag``: it then re-anchors instead of running a long burst to catch up), or on request.
"""
from dataclasses import dataclass
import math
import time

NS_PER_S = 1_000_000_000


class Pacer:
    """
    Maps simulation time [s] to absolute monotonic deadlines [ns].

    ``real_time_factor`` is simulation seconds per wall second (2.0 runs twice as fast as
    the wall clock). ``max_lag`` [s of wall time]: a step whose deadline is further than
    this in the past re-anchors the mapping at that step (counted in ``resyncs``).
    """

    def __init__(self, real_time_factor=1.0, max_lag=0.25):
        self._rtf = _checked_rtf(real_time_factor)
        self.max_lag_ns = int(max_lag * NS_PER_S)
        self._wall_anchor = None
        self._sim_anchor = 0.0
        self.resyncs = 0

    @property
    def real_time_factor(self):
        """Return the simulation seconds per wall second [-]."""
        return self._rtf

    @property
    def anchored(self):
        """Return True once :meth:`anchor` has fixed the sim-to-wall mapping."""
        return self._wall_anchor is not None

    def anchor(self, sim_time, wall_ns):
        """Fix the mapping: simulation time ``sim_time`` [s] happens at ``wall_ns`` [ns]."""
        self._sim_anchor = float(sim_time)
        self._wall_anchor = int(wall_ns)

    def set_real_time_factor(self, real_time_factor, sim_time, wall_ns):
        """Change the rate, re-anchoring at (sim_time [s], wall_ns [ns]): time stays continuous."""
        self._rtf = _checked_rtf(real_time_factor)
        self.anchor(sim_time, wall_ns)

    def deadline_ns(self, sim_time):
        """Absolute monotonic time [ns] at which simulation time ``sim_time`` [s] is due."""
        if self._wall_anchor is None:
            raise RuntimeError('Pacer.deadline_ns before anchor()')
        dt_wall = (sim_time - self._sim_anchor) / self._rtf
        return self._wall_anchor + int(round(dt_wall * NS_PER_S))

    def next_deadline(self, sim_time, now_ns):
        """
        Deadline [ns] for the step to ``sim_time`` [s] as seen at ``now_ns`` [ns].

        Re-anchors first (so the returned deadline is ``now_ns``) if the step is more than
        ``max_lag`` late, or if the mapping is not anchored yet.
        """
        if self._wall_anchor is None:
            self.anchor(sim_time, now_ns)
            return now_ns
        deadline = self.deadline_ns(sim_time)
        if now_ns - deadline > self.max_lag_ns:
            self.anchor(sim_time, now_ns)
            self.resyncs += 1
            return now_ns
        return deadline


def _checked_rtf(real_time_factor):
    rtf = float(real_time_factor)
    if not math.isfinite(rtf) or rtf <= 0.0:
        raise ValueError(f'real_time_factor = {real_time_factor!r}: must be finite and > 0')
    return rtf


@dataclass(frozen=True)
class LatenessSummary:
    """Figures over one reporting window (times in seconds unless named otherwise)."""

    ticks: int                 # paced steps in the window
    p50: float                 # median wake-up lateness [s]
    p99: float                 # 99th percentile lateness [s]
    maximum: float             # worst lateness [s]
    overruns: int              # steps that ended past the next step's deadline (missed)
    overruns_total: int        # since start
    ticks_total: int           # since start
    real_time_factor: float    # achieved: simulation seconds / wall seconds over the window
    wall_time: float           # window length [s]
    sim_time: float            # simulation time advanced in the window [s]


class LatenessStats:
    """
    Collects per-step lateness [ns] and reports windows of it.

    ``record(lateness_ns, overrun)`` after each paced step (lateness = wake-up time minus
    deadline, >= 0 in practice); ``summary(wall_ns, sim_time)`` closes the window and returns
    a :class:`LatenessSummary`. Steps that were not paced (fast mode) record nothing, but the
    achieved real-time factor is still reported from the clock arguments.
    """

    def __init__(self, wall_ns=None, sim_time=0.0):
        self._samples = []
        self._overruns = 0
        self.overruns_total = 0
        self.ticks_total = 0
        self._window_wall0 = wall_ns
        self._window_sim0 = float(sim_time)

    def start(self, wall_ns, sim_time):
        """Open a fresh window at wall time ``wall_ns`` [ns] and ``sim_time`` [s]."""
        self._samples = []
        self._overruns = 0
        self._window_wall0 = int(wall_ns)
        self._window_sim0 = float(sim_time)

    def record(self, lateness_ns, overrun=False):
        """
        Add one paced step: its wake-up lateness [ns] and whether it overran.

        A step overruns (a tick is missed) when it finishes after the deadline of the step
        that follows it: the loop is then behind the wall clock.
        """
        lateness_ns = max(0, int(lateness_ns))
        self._samples.append(lateness_ns)
        self.ticks_total += 1
        if overrun:
            self._overruns += 1
            self.overruns_total += 1

    def rebase_sim(self, sim_time):
        """Keep the window but restart its simulation-time origin (after a reset) [s]."""
        self._window_sim0 = float(sim_time)

    def summary(self, wall_ns, sim_time):
        """Close the window at (``wall_ns`` [ns], ``sim_time`` [s]) and open the next one."""
        samples = sorted(self._samples)
        wall = 0.0 if self._window_wall0 is None else (wall_ns - self._window_wall0) / NS_PER_S
        sim = sim_time - self._window_sim0
        result = LatenessSummary(
            ticks=len(samples),
            p50=percentile(samples, 0.50) / NS_PER_S,
            p99=percentile(samples, 0.99) / NS_PER_S,
            maximum=(samples[-1] / NS_PER_S) if samples else 0.0,
            overruns=self._overruns,
            overruns_total=self.overruns_total,
            ticks_total=self.ticks_total,
            real_time_factor=(sim / wall) if wall > 0.0 else 0.0,
            wall_time=wall,
            sim_time=sim,
        )
        self.start(wall_ns, sim_time)
        return result


def percentile(sorted_values, fraction):
    """
    Nearest-rank percentile of an ascending sequence (0 for an empty one).

    ``fraction`` in [0, 1]; the value at rank ceil(fraction * n) (1-based), the usual
    definition for latency figures (p99 of 1000 samples is the 990th smallest).
    """
    n = len(sorted_values)
    if n == 0:
        return 0
    rank = max(1, math.ceil(fraction * n))
    return sorted_values[min(n, rank) - 1]


def set_timer_slack(slack_ns=1):
    """
    Ask Linux for a fine timer slack for this thread (default 50 us); True on success.

    Lowers the wake-up error of every sleep of the calling thread. Does nothing (False) where
    ``prctl`` is unavailable.
    """
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_timerslack = 29
        return libc.prctl(pr_set_timerslack, int(slack_ns), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def sleep_until(deadline_ns, spin_ns=120_000, clock=time.monotonic_ns, sleep=time.sleep):
    """
    Block until the monotonic clock reaches ``deadline_ns`` [ns]; return the wake time [ns].

    Sleeps (``clock_nanosleep`` underneath ``time.sleep``) until ``spin_ns`` before the
    deadline, then busy-waits the rest: the kernel's wake-up latency (typically 50-150 us on
    a virtual machine) is absorbed by the spin at the cost of roughly ``spin_ns / period`` of
    one core. ``spin_ns=0`` sleeps only. Returns at once if the deadline has passed.
    """
    now = clock()
    remaining = deadline_ns - now - spin_ns
    if remaining > 0:
        sleep(remaining / NS_PER_S)
        now = clock()
    while now < deadline_ns:
        now = clock()
    return now
