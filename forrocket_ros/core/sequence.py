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
"""
from dataclasses import dataclass
from typing import Optional, Tuple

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
class Sequence:
    """Everything one body does besides its engine and parachutes (module docstring)."""

    separation: Optional[Separation] = None
    ignition: Optional[Ignition] = None       # upper stages only
    jettisons: Tuple[Jettison, ...] = ()
    despin_time: Optional[float] = None

    def jettison(self, name):
        """Return the Jettison called name, or None."""
        for j in self.jettisons:
            if j.name == name:
                return j
        return None


NO_SEQUENCE = Sequence()
