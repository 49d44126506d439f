"""
Mission elapsed time (MET): the T+ a person reads, counted from ignition.

The simulation's own times are the clock (``/clock``, message stamps: since the node started)
and the flight's time (since the start or the last reset). Neither is what an avionics
engineer means by "apogee at T+24 s": that counts from ignition (T+0), and rail clear /
burnout / apogee are quoted as times after it. :class:`MissionClock` follows one flight's
events and turns any flight time into MET; :func:`fixed` and :func:`t_plus` write numbers for
people (never ``-0.0``).
"""
import math


class MissionClock:
    """
    Ignition and rail-clear times of the current flight, learnt from its events.

    ``observe(event)`` takes every event in order (anything with ``name`` and ``t``, the
    flight time [s]): the first ``ignition`` sets T+0 (a later stage's ignition does not move
    it), the first ``rail_clear`` the liftoff time, and ``reset`` forgets both (a new flight
    on the pad). ``met(t)`` [s since ignition] and ``since_rail_clear(t)`` [s] are None
    before those events.
    """

    def __init__(self):
        self.ignition = None       # flight time of the first ignition [s]
        self.rail_clear = None     # flight time of rail clear [s]

    def observe(self, event):
        """Update from one event (in order); return the event's MET [s] or None."""
        name = event.name
        if name == 'reset':
            self.ignition = None
            self.rail_clear = None
        elif name == 'ignition' and self.ignition is None:
            self.ignition = float(event.t)
        elif name == 'rail_clear' and self.rail_clear is None:
            self.rail_clear = float(event.t)
        return self.met(event.t)

    def met(self, t):
        """Return the mission elapsed time of flight time ``t`` [s], None before ignition."""
        if self.ignition is None or t is None or not math.isfinite(t):
            return None
        return float(t) - self.ignition

    def since_rail_clear(self, t):
        """Return the time since rail clear (liftoff) of flight time ``t`` [s], or None."""
        if self.rail_clear is None or t is None or not math.isfinite(t):
            return None
        return float(t) - self.rail_clear


def met_of_events(events):
    """Return the MET [s] (or None) of each event of one flight, in order."""
    clock = MissionClock()
    return [clock.observe(e) for e in events]


def fixed(x, digits=1):
    """Return ``x`` written with ``digits`` decimals, never as ``-0.0`` (``nan`` as text)."""
    if not isinstance(x, (int, float)) or not math.isfinite(x):
        return 'nan' if isinstance(x, float) and math.isnan(x) else str(x)
    text = f'{x:.{digits}f}'
    if text.startswith('-') and float(text) == 0.0:
        text = text[1:]
    return text


def t_plus(met, digits=3):
    """Return ``'T+12.345 s'`` for a MET [s] (``'T-3.000 s'`` before ignition, ``'T+?'``)."""
    if met is None or not math.isfinite(met):
        return 'T+?'
    text = fixed(abs(met), digits)
    sign = '-' if met < 0.0 and float(text) != 0.0 else '+'
    return f'T{sign}{text} s'
