"""
A body's flight sequence beyond the single-stage flight: separation, ignition, jettison, despin.

Plain frozen descriptions (``shared/docs/model.md``, "Stages and in-flight mass changes"),
built by the config readers and read by ``flight.Flight`` (which applies them at their
times, as known discontinuities) and ``staging.StagedFlight`` (which spawns the upper stage
at a separation). Times [s] are on the flight clock: after stage 1's ignition (ForRocket's
X+; the pad ignition, by time or by the launch command), unless named a delay; masses [kg].

- ``Separation``: the body sheds ``upper_mass`` [kg] (the stages above it leave) by time
  (``time``), by event (``delay`` [s] after this body's burnout) or by command only; a
  command before this body's burnout is refused unless ``before_burnout``.
- ``Ignition``: an upper stage's engine start by time (``time``, on the common clock, at or
  after the separation; an earlier time ignites at the separation), by event (``delay``
  [s] after the separation) or by command only.
- ``Jettison``: ``mass`` [kg] of inert mass (a fairing) leaves at ``time`` (None: by
  command only); the mass drops at that instant, nothing else changes.
- ``despin_time``: the body roll rate (about body x, relative to inertial space) is set to
  zero at that instant (a yo-yo despin; None: by command only).
- ``ProgramAttitude``: between ``start`` and ``end`` the attitude follows the table (3-2-1
  azimuth, elevation, roll [rad] relative to the launch pad's NED frame, linear between rows,
  end rows held) and the body rates are those of that attitude; outside, free 6-DoF.
"""
from bisect import bisect_right
from dataclasses import dataclass
from typing import Optional, Tuple

from forrocket_ros.core.frames import dcm_ecef_eci, dcm_to_quat, euler321_to_dcm, mat_mul

PROGRAM_H = 1e-3     # central-difference half step of the programmed attitude's rates [s]

SEPARATION_TRIGGERS = ('time', 'burnout', 'command')
IGNITION_TRIGGERS = ('time', 'separation', 'command')


@dataclass(frozen=True)
class Separation:
    """Separation of the stages above this body (see the module docstring)."""

    trigger: str                 # 'time', 'burnout' or 'command'
    time: Optional[float]        # after stage 1's ignition [s] (trigger 'time')
    delay: float                 # after this body's burnout [s] (trigger 'burnout')
    upper_mass: float            # mass leaving with the upper stages [kg]
    before_burnout: bool         # a command before this body's burnout is accepted
    # separation impulse: the bodies' relative speed along the stack's body x axis just after
    # it [m/s] (springs, a piston); shared so the momentum is conserved; 0 = none
    delta_v: float = 0.0


@dataclass(frozen=True)
class Ignition:
    """An upper stage's engine start (see the module docstring)."""

    trigger: str                 # 'time', 'separation' or 'command'
    time: Optional[float]        # after stage 1's ignition [s] (trigger 'time')
    delay: float                 # after the separation [s] (trigger 'separation')

    def time_after(self, t_separation, clock0):
        """
        Return the simulation time [s] of ignition (None: by command).

        ``t_separation`` [s]: simulation time of the separation; ``clock0`` [s]: simulation
        time of stage 1's ignition. A time before the separation ignites at the separation.
        """
        if self.trigger == 'time':
            return max(clock0 + self.time, t_separation)
        if self.trigger == 'separation':
            return t_separation + self.delay
        return None


@dataclass(frozen=True)
class Jettison:
    """Inert mass shed in flight (a fairing)."""

    name: str
    mass: float                  # [kg]
    time: Optional[float]        # after stage 1's ignition [s]; None: by command only


@dataclass(frozen=True)
class ProgramAttitude:
    """A programmed attitude (module docstring); times after stage 1's ignition [s]."""

    times: Tuple[float, ...]
    azimuth: Tuple[float, ...]       # [rad], clockwise from north
    elevation: Tuple[float, ...]     # [rad]
    roll: Tuple[float, ...]          # [rad]
    start: float
    end: float

    def knots(self):
        """Return the times [s] where the programmed motion changes: start, rows, end."""
        inner = [t for t in self.times if self.start < t < self.end]
        return [self.start] + inner + [self.end]

    def angles(self, tau, mid):
        """
        Return (azimuth, elevation, roll) [rad] at flight-clock time tau [s].

        Evaluated on the table's linear piece that holds ``mid`` [s] (extended beyond it), so
        the attitude is smooth within one interval between knots.
        """
        ts = self.times
        if mid <= ts[0] or mid >= ts[-1]:
            i = 0 if mid <= ts[0] else len(ts) - 1
            return self.azimuth[i], self.elevation[i], self.roll[i]
        i = bisect_right(ts, mid) - 1
        f = (tau - ts[i]) / (ts[i + 1] - ts[i])
        return tuple(col[i] + f * (col[i + 1] - col[i])
                     for col in (self.azimuth, self.elevation, self.roll))

    def c_bi(self, t, c0, mid, c_ne_pad):
        """Return C^BI [-] at simulation time t [s] (clock zero c0 [s]): C^BN C^NE C^EI(t)."""
        psi, theta, phi = self.angles(t - c0, mid)
        return mat_mul(mat_mul(euler321_to_dcm(psi, theta, phi), c_ne_pad), dcm_ecef_eci(t))

    def omega(self, t, c0, mid, c_ne_pad):
        """Return the programmed body rates [rad/s] at t [s]: [w x] = -dC/dt C^T."""
        h = PROGRAM_H
        a = self.c_bi(t - h, c0, mid, c_ne_pad)
        b = self.c_bi(t + h, c0, mid, c_ne_pad)
        c = self.c_bi(t, c0, mid, c_ne_pad)
        d = [[(b[i][j] - a[i][j]) / (2.0 * h) for j in range(3)] for i in range(3)]
        w = [[-sum(d[i][k] * c[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
        return (0.5 * (w[2][1] - w[1][2]), 0.5 * (w[0][2] - w[2][0]),
                0.5 * (w[1][0] - w[0][1]))

    def state(self, t, c0, mid, c_ne_pad, q_ref=None):
        """Return (q_BI, omega_b) at t [s]; q's sign follows q_ref when given."""
        q = dcm_to_quat(self.c_bi(t, c0, mid, c_ne_pad))
        if q_ref is not None and sum(x * y for x, y in zip(q, q_ref)) < 0.0:
            q = tuple(-x for x in q)
        return q, self.omega(t, c0, mid, c_ne_pad)

    def rates(self, t, c0, mid, c_ne_pad, q_now):
        """Return (dq/dt, domega/dt) of the programmed attitude at t [s] (central diffs)."""
        h = PROGRAM_H
        qa, wa = self.state(t - h, c0, mid, c_ne_pad, q_now)
        qb, wb = self.state(t + h, c0, mid, c_ne_pad, q_now)
        k = 0.5 / h
        return (tuple((b - a) * k for a, b in zip(qa, qb)),
                tuple((b - a) * k for a, b in zip(wa, wb)))


@dataclass(frozen=True)
class Sequence:
    """Everything one body does besides its engine and parachutes (module docstring)."""

    separation: Optional[Separation] = None
    ignition: Optional[Ignition] = None       # upper stages only
    jettisons: Tuple[Jettison, ...] = ()
    despin_time: Optional[float] = None
    program: Optional[ProgramAttitude] = None

    def jettison(self, name):
        """Return the Jettison called name, or None."""
        for j in self.jettisons:
            if j.name == name:
                return j
        return None


NO_SEQUENCE = Sequence()
