"""
Example recovery avionics logic, free of ROS: barometer-only apogee detection and deployments.

:class:`ApogeeDetector` (driven by ``test_avionics_logic.py`` with synthetic flights, by the
``avionics`` node over ROS) works on the pressure altitude above the pad:

1. on the pad, the ground reference is the mean pressure altitude (US 1976 inverse,
   ``atmosphere.pressure_altitude``) of ``ground_samples`` readings, leaving out the newest
   ``ground_delay`` so that the first metres of a slow lift-off do not move it;
2. a two-state (height, vertical speed) Kalman filter with a white-acceleration model smooths
   the altitude; the measurement variance comes from the message's pressure variance scaled
   by dh/dp at the current pressure;
3. launch is declared when the filtered height exceeds ``launch_altitude``;
4. apogee is locked out (a) for ``lockout_time`` after launch and (b) while the filtered
   upward speed is above ``lockout_speed`` and for ``lockout_hold`` after it last was (a
   "Mach delay" that re-arms itself). Near Mach 1 the static port over-reads (transonic
   error), so the altitude dips by tens to hundreds of metres and then comes back: the dip
   makes the filtered speed fall (a false apogee), its recovery makes it shoot up. The
   recovery re-arms the lockout; the dip itself starts just after the speed was last above
   ``lockout_speed`` (~Mach 0.45 by default, well below the transonic window), so the hold
   covers it as long as the vehicle slows through the window (Mach 1.1 to 1.0, ~34 m/s) in
   less than ``lockout_hold``: at 1 g deceleration that takes 3.4 s. A real apogee is at
   least ``lockout_speed / deceleration`` after the speed last exceeded ``lockout_speed``
   (15 s at 1 g), so the hold does not delay the detection unless the vehicle decelerates
   faster than ``lockout_speed / lockout_hold`` (37 m/s^2 by default) at that speed;
5. apogee: ``descending_samples`` consecutive filtered vertical speeds below
   ``-descent_speed`` -> deploy the drogue;
6. main: after apogee, ``main_samples`` consecutive filtered heights below
   ``main_altitude`` -> deploy the main;
7. fallback timers (0 = off): ``backup_time`` after launch with no apogee detected, deploy
   the drogue anyway (``apogee_by`` = 'timer'); ``main_backup_time`` after the drogue with
   no main height confirmed, deploy the main (``main_by`` = 'timer'). They cover a
   barometer that freezes (stuck: the filtered speed settles at 0 and never confirms the
   descent, see test_faults_avionics.py) or saturates. Set ``backup_time`` a few seconds
   after the predicted apogee. The timers run on the readings' stamps; :meth:`tick` runs
   them from another clock when readings stop altogether (a barometer that is off).
"""
from collections import deque
from dataclasses import dataclass, fields
import math

from forrocket_ros.core.atmosphere import pressure_altitude

PAD, ASCENT, DESCENT, MAIN, DONE = 'pad', 'ascent', 'descent', 'main', 'done'
DISARMED = 'disarmed'


@dataclass(frozen=True)
class AvionicsConfig:
    """Detector settings (SI units); the ROS parameters of the same names."""

    drogue_canopy: str = 'drogue'     # canopy commanded at apogee ('' = none)
    main_canopy: str = 'main'         # canopy commanded at main_altitude ('' = none)
    main_altitude: float = 150.0      # height above the pad for the main [m]
    launch_altitude: float = 20.0     # filtered height above the pad that declares launch [m]
    lockout_time: float = 2.0         # no apogee decision this long after launch [s]
    lockout_speed: float = 150.0      # filtered upward speed that holds the lockout [m/s]
    lockout_hold: float = 4.0         # the lockout holds this long after that speed [s]
    descent_speed: float = 0.5        # filtered vertical speed must be below -this [m/s]
    descending_samples: int = 8       # consecutive samples confirming apogee [-]
    main_samples: int = 5             # consecutive samples confirming the main height [-]
    ground_samples: int = 50          # pad readings averaged for the ground reference [-]
    ground_delay: int = 100           # newest pad readings left out of the reference [-]
    process_noise: float = 200.0      # white acceleration spectral density [m^2/s^3]
    pressure_noise: float = 1.5       # pressure sigma when the message gives none [Pa]
    backup_time: float = 0.0          # fallback: drogue this long after launch [s] (0 = off)
    main_backup_time: float = 0.0     # fallback: main this long after the drogue [s] (0 = off)

    def __post_init__(self):
        """Validate: raise ValueError naming the field and the value."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type is float:
                if isinstance(value, bool) or not isinstance(value, (int, float)) \
                        or not math.isfinite(value):
                    raise ValueError(f'avionics {f.name} = {value!r}: expected a finite number')
                if value < 0.0 or (value == 0.0 and f.name not in _MAY_BE_ZERO):
                    raise ValueError(f'avionics {f.name} = {value!r}: expected > 0')
            elif f.type is int:
                if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                    raise ValueError(f'avionics {f.name} = {value!r}: expected an integer >= 1')
            elif not isinstance(value, str):
                raise ValueError(f'avionics {f.name} = {value!r}: expected a canopy name')


_MAY_BE_ZERO = ('lockout_time', 'descent_speed', 'lockout_hold', 'backup_time',
                'main_backup_time')


class ApogeeDetector:
    """
    Barometer-only flight-state machine; feed it every reading with :meth:`update`.

    ``update(t, pressure, variance=0.0)`` with the sample time [s], static pressure [Pa] and
    its variance [Pa^2] (0 = unknown: ``pressure_noise`` is used) returns the canopy names to
    deploy now (usually empty). ``state`` is 'pad', 'ascent', 'descent' (drogue commanded),
    'main' (main commanded), 'done' or 'disarmed' (see :meth:`check_launch`); ``height`` [m]
    and ``vertical_speed`` [m/s] are the filtered estimates above the pad; ``apogee_time`` /
    ``apogee_height`` the detection.

    Readiness: the ground reference is complete (``ready``) once ``ground_samples +
    ground_delay`` pad readings are in; ``ready_time`` [s] is the stamp of the reading that
    completed it. Launch is never declared before that. A detector that learns of a launch
    it did not see from the pad (:meth:`check_launch`) disarms itself for good (until
    :meth:`reset`): its reference would be a height in flight, so its main would fire
    kilometres too high.
    """

    def __init__(self, config=None):
        self.config = config or AvionicsConfig()
        self.reset()

    def reset(self):
        """Back to the pad: forget the ground reference and the filter."""
        self.state = PAD
        self.ground = None
        self.first_time = None       # stamp of the first reading [s]
        self.ready_time = None       # stamp of the reading that completed the reference [s]
        self.disarm_reason = ''
        self._pad = deque(maxlen=self.config.ground_samples + self.config.ground_delay)
        self.height = 0.0
        self.vertical_speed = 0.0
        self._p = None               # covariance (p00, p01, p11)
        self._t = None
        self.launch_time = None
        self.apogee_time = None
        self.apogee_height = None
        self.max_height = 0.0
        self.last_fast = -math.inf
        self._descending = 0
        self._below_main = 0
        self.rejected = 0
        self.apogee_by = None        # 'baro' or 'timer' (the fallback)
        self.main_by = None

    def update(self, t, pressure, variance=0.0):
        """Process one reading; return a list of canopy names to deploy now."""
        if not (math.isfinite(t) and math.isfinite(pressure) and pressure > 0.0):
            self.rejected += 1
            return []
        if self._t is not None and not t > self._t:
            self.rejected += 1                      # duplicate or out of order
            return []
        if self.state == DISARMED:
            return []
        if self.first_time is None:
            self.first_time = t
        h_abs = pressure_altitude(pressure)
        sigma_p = math.sqrt(variance) if variance > 0.0 else self.config.pressure_noise
        dh_dp = abs(pressure_altitude(pressure + 1.0) - h_abs)   # [m/Pa]
        r = (sigma_p * dh_dp) ** 2 + 1e-6
        if self.state == PAD:
            self._pad.append(h_abs)
            n = max(1, len(self._pad) - self.config.ground_delay)
            self.ground = sum(self._pad[i] for i in range(n)) / n
            if self.ready_time is None and self.ready:
                self.ready_time = t
        z = h_abs - self.ground
        self._filter(t, z, r)
        return self._decide(t)

    @property
    def ready(self):
        """Return True once the ground reference holds all its pad readings."""
        return self.ready_time is not None or len(self._pad) == self._pad.maxlen

    def check_launch(self, t_launch):
        """
        Check a launch (ignition) at clock time ``t_launch`` [s] against what was seen.

        Unless the reference was complete before ``t_launch`` (``ready_time`` <=
        ``t_launch``), the detector disarms (state 'disarmed', no deployments ever) and
        returns the reason; otherwise returns ''. Idempotent.
        """
        if self.state == DISARMED:
            return self.disarm_reason
        if self.ready_time is not None and self.ready_time <= t_launch:
            return ''
        if self.first_time is None or self.first_time > t_launch:
            why = 'no pad reading before it'
        else:
            why = (f'only {len(self._pad)} of {self._pad.maxlen} pad readings before it '
                   '(ground_samples + ground_delay)')
        self.state = DISARMED
        self.disarm_reason = (f'launch at t = {t_launch:.3f} s before the ground reference was '
                              f'complete ({why}): disarmed, no deployments')
        return self.disarm_reason

    def tick(self, t):
        """Run only the fallback timers at time t [s] (no reading); return canopies."""
        if not math.isfinite(t) or self.state in (PAD, DONE):
            return []
        return self._backup(t)

    def _backup(self, t):
        c = self.config
        out = []
        if self.state == ASCENT and c.backup_time > 0.0 and \
                t >= self.launch_time + c.backup_time:
            self.state = DESCENT
            self.apogee_time = t
            self.apogee_height = self.max_height
            self.apogee_by = 'timer'
            if c.drogue_canopy:
                out.append(c.drogue_canopy)
        elif self.state == DESCENT and c.main_backup_time > 0.0 and \
                t >= self.apogee_time + c.main_backup_time:
            self.state = MAIN if c.main_canopy else DONE
            self.main_by = 'timer'
            if c.main_canopy:
                out.append(c.main_canopy)
        return out

    # ------------------------------------------------------------------ filter
    def _filter(self, t, z, r):
        if self._t is None or self._p is None:
            self.height, self.vertical_speed = z, 0.0
            self._p = (r, 0.0, 100.0)
            self._t = t
            return
        dt = t - self._t
        self._t = t
        q = self.config.process_noise
        p00, p01, p11 = self._p
        x = self.height + self.vertical_speed * dt
        v = self.vertical_speed
        p00 = p00 + 2.0 * dt * p01 + dt * dt * p11 + q * dt ** 3 / 3.0
        p01 = p01 + dt * p11 + q * dt * dt / 2.0
        p11 = p11 + q * dt
        s = p00 + r
        k0 = p00 / s
        k1 = p01 / s
        innovation = z - x
        self.height = x + k0 * innovation
        self.vertical_speed = v + k1 * innovation
        self._p = ((1.0 - k0) * p00, (1.0 - k0) * p01, p11 - k1 * p01)

    # ------------------------------------------------------------------ decisions
    def _decide(self, t):
        c = self.config
        out = []
        if self.state == PAD:
            if self.height > c.launch_altitude and self.ready:
                self.state = ASCENT
                self.launch_time = t
            else:
                return out
        if self.state == ASCENT:
            self.max_height = max(self.max_height, self.height)
            v = self.vertical_speed
            if v > c.lockout_speed:
                self.last_fast = t
            locked = t < self.launch_time + c.lockout_time or t < self.last_fast + c.lockout_hold
            if not locked and v < -c.descent_speed:
                self._descending += 1
            else:
                self._descending = 0
            if self._descending >= c.descending_samples:
                self.state = DESCENT
                self.apogee_time = t
                self.apogee_height = self.max_height
                self.apogee_by = 'baro'
                if c.drogue_canopy:
                    out.append(c.drogue_canopy)
                return out
            return self._backup(t)
        if self.state == DESCENT:
            if self.height < c.main_altitude and self.vertical_speed < 0.0:
                self._below_main += 1
            else:
                self._below_main = 0
            if self._below_main >= c.main_samples:
                self.state = MAIN if c.main_canopy else DONE
                self.main_by = 'baro'
                if c.main_canopy:
                    out.append(c.main_canopy)
                return out
            return self._backup(t)
        return out
