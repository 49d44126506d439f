"""
The stepping API of a multi-stage vehicle: the stack, then every body to its own landing.

``StagedFlight(config)`` flies a config with ``config.stages`` (2 or 3
``schema.StageConfig``; ``shared/docs/model.md``, "Stages and in-flight mass changes"):

- body 0 is stage 1: the stack on the pad (its vehicle's inert mass includes the stages
  above it, as in ForRocket's files), after the separation the spent stage, which sheds
  ``Separation.upper_mass`` at that instant and flies on to its landing (ballistic or
  under its own canopies) with its own tables;
- at each separation the next stage is spawned as a new body from the state of the body it
  leaves at that instant exactly (position, velocity, attitude, body rates; no impulse), in
  free flight (no rail), having passed apogee if that body had (with ``separation.delta_v``
  the bodies part at that relative speed along the stack's body x axis, the momentum
  conserved: the lower body is slowed by ``delta_v m_upper / m_stack``, the upper one moves
  ``delta_v`` ahead of it); its engine ignites by its
  ``Ignition`` (time, separation + delay, or the ignite() command);
- every body is a ``flight.Flight`` (its own events, apogee, IIP, landing); the flight is
  over when every body has landed or reached the end-time cap.

Times are simulation times [s]. Body names are the stage names (``config.stages[i].name``).
``advance_to`` returns ``(body name, Event)`` pairs in time order.
"""
import dataclasses

from forrocket_ros.core.dynamics import FREE_V
from forrocket_ros.core.flight import Flight
from forrocket_ros.errors import CommandError

_FROM_CONFIG = object()


def body_config(config, index):
    """Return the single-body SimConfig of stage ``index`` of a multi-stage config."""
    st = config.stages[index]
    return dataclasses.replace(config, name=f'{config.name} {st.name}', vehicle=st.vehicle,
                               engine=st.engine, recovery=st.recovery, stages=(),
                               sequence=st.sequence)


class StagedFlight:
    """A multi-stage flight (module docstring): ``bodies`` in spawn order, one per stage."""

    def __init__(self, config, ignition_time=_FROM_CONFIG):
        """Put the stack on the pad at t = 0 (``ignition_time`` as for flight.Flight)."""
        self.config = config
        self.stages = config.stages
        if len(self.stages) < 2:
            raise ValueError('StagedFlight needs a config with 2 or 3 stages')
        kw = {} if ignition_time is _FROM_CONFIG else {'ignition_time': ignition_time}
        first = Flight(body_config(config, 0), sequence=self.stages[0].sequence, **kw)
        self.bodies = [first]
        self.names = [self.stages[0].name]
        self.t = 0.0

    # ------------------------------------------------------------------ state

    @property
    def landed(self):
        """Return True when every stage has separated and every body has landed."""
        return len(self.bodies) == len(self.stages) and all(f.landed for f in self.bodies)

    @property
    def ended(self):
        """Return True when no body can fly on (each landed or at the end-time cap)."""
        return all(f.landed or f.ended for f in self.bodies) and (
            len(self.bodies) == len(self.stages) or self.bodies[-1].landed
            or self.bodies[-1].ended)

    def body(self, name):
        """Return the Flight of the body called name (KeyError if not flying yet)."""
        try:
            return self.bodies[self.names.index(name)]
        except ValueError:
            raise KeyError(name) from None

    def carrier(self, stage_index):
        """Return the Flight that carries stage ``stage_index`` now (0 = stage 1)."""
        return self.bodies[min(stage_index, len(self.bodies) - 1)]

    # ------------------------------------------------------------------ stepping

    def advance_to(self, t):
        """Advance every body to time t [s]; return the new (body name, Event) pairs."""
        t = float(t)
        out = []
        while len(self.bodies) < len(self.stages):
            stack = self.bodies[-1]
            sep = next((e for e in stack.peek_events(t) if e.name == 'separation'), None)
            if sep is None:
                break
            out.extend((self.names[-1], e) for e in stack.advance_to(sep.t))
            self._spawn()
        for name, f in zip(self.names, self.bodies):
            out.extend((name, e) for e in f.advance_to(max(t, f.t)))
        self.t = t
        out.sort(key=lambda p: p[1].t)
        return out

    def peek_events(self, t):
        """Return the (body, Event) pairs ahead up to t [s] of the bodies flying now."""
        out = []
        for name, f in zip(self.names, self.bodies):
            out.extend((name, e) for e in f.peek_events(t))
        out.sort(key=lambda p: p[1].t)
        return out

    def _spawn(self):
        """Start the next stage from the state of the body it leaves, now."""
        stack = self.bodies[-1]
        t0, y, apogee = stack.free_state()
        sep = stack.sequence.separation
        if sep is not None and sep.delta_v:     # the upper body: delta_v ahead of the lower
            for i, x_i in zip(range(FREE_V.start, FREE_V.stop), stack.detail().c_bi[0]):
                y[i] += sep.delta_v * x_i
        k = len(self.bodies)
        st = self.stages[k]
        ign = st.sequence.ignition
        clock0 = self.bodies[0]._clock0
        t_ign = ign.time_after(t0, clock0) if ign is not None else None
        f = Flight(body_config(self.config, k), ignition_time=t_ign, sequence=st.sequence,
                   start=(t0, y, apogee), clock0=clock0)
        self.bodies.append(f)
        self.names.append(st.name)

    # ------------------------------------------------------------------ commands

    def separate(self):
        """Separate the next stage now (CommandError with the reason when impossible)."""
        if len(self.bodies) == len(self.stages):
            raise CommandError('separate', None, 'every stage has separated already')
        self.bodies[-1].separate()
        self._spawn()

    def ignite(self, stage):
        """Ignite the named upper stage's engine now (CommandError if impossible)."""
        if stage == self.names[0] and self.bodies[0].phase == 'pad':
            self.bodies[0].launch()
            return
        self._named(stage, 'ignite').ignite()

    def jettison(self, stage, name):
        """Jettison mass ``name`` of the named stage's body now (CommandError if impossible)."""
        self._named(stage, 'jettison').jettison(name)

    def despin(self, stage):
        """Despin the named stage's body now (CommandError if impossible)."""
        self._named(stage, 'despin').despin()

    def _named(self, stage, command):
        names = [s.name for s in self.stages]
        if stage not in names:
            raise CommandError(command, stage, f'unknown stage (known: {", ".join(names)})')
        if stage not in self.names:
            raise CommandError(command, stage, 'that stage has not separated yet')
        return self.body(stage)
