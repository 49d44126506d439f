"""
Sensor faults: a layer applied to the samples the sensor models produce (no rclpy).

The sensor models stay nominal; :class:`SensorFaults` rewrites (or drops) each sample while
a fault on its sensor is active. A fault is anything with the attributes of
``config.faults.Fault`` (``id``, ``target``, ``kind``, ``value``, ``sigma``, ``limit``,
``low``, ``high``, ``probability_per_sample``); targets 'accel', 'gyro' (the ImuSample),
'baro' (BaroSample), 'gnss' (GnssSample), 'mag' (MagSample). Effects (docs/FAULTS.md):

* off: the sample is dropped (accel/gyro: the whole ImuSample);
* stuck: the value fields of the last sample output before the fault started, repeated
  exactly (the stamps ``t`` / ``t_available`` stay current); with no earlier sample the first
  sample under the fault is the one held;
* bias: ``value`` added (accel [m/s^2], gyro [rad/s], mag [T] per axis of the sensor frame;
  baro [Pa] with the pressure altitude recomputed; gnss: a NED offset [m] of the position);
* noise: zero-mean Gaussian noise of standard deviation ``sigma`` added per axis (same
  units), drawn from the fault's own Generator (so no other stream shifts);
* spike: ``value`` added on a sample with probability ``probability_per_sample`` (one uniform
  draw per sample from the fault's Generator unless that probability is 1);
* saturate: accel/gyro/mag clipped per axis to +-``limit`` (and the IMU's saturated flag set
  when clipped); baro pressure clipped to [``low``, ``high``] Pa.

Several faults on one sensor apply in the order they started. GNSS samples without a fix
pass unchanged (their position fields are NaN).
"""
import dataclasses
import math

from forrocket_ros.constants import A as WGS84_A, E2
from forrocket_ros.core.atmosphere import pressure_altitude
from forrocket_ros.sensors.samples import BaroSample, GnssSample, ImuSample, MagSample

_TARGET_OF = {ImuSample: ('accel', 'gyro'), BaroSample: ('baro',), GnssSample: ('gnss',),
              MagSample: ('mag',)}
_FIELD = {'accel': 'accel', 'gyro': 'gyro', 'mag': 'field'}
_SAT_FLAG = {'accel': 'accel_saturated', 'gyro': 'gyro_saturated'}
_GNSS_HELD = ('fix', 'lat', 'lon', 'height', 'vel_ned', 'h_acc', 'v_acc', 'speed_acc',
              'satellites', 'position_covariance_enu')
_BARO_HELD = ('pressure', 'temperature', 'pressure_altitude')


def ned_offset_to_llh(lat_deg, lon_deg, height, offset_ned):
    """
    Return (lat [deg], lon [deg], height [m]) moved by a small NED offset [m] (WGS84).

    First order in the offset: dlat = dN / (M + h), dlon = dE / ((N + h) cos lat), dh = -dD,
    with the meridian (M) and prime-vertical (N) radii of curvature at the latitude.
    """
    lat = math.radians(lat_deg)
    s2 = math.sin(lat) ** 2
    w = math.sqrt(1.0 - E2 * s2)
    r_n = WGS84_A / w
    r_m = WGS84_A * (1.0 - E2) / (w * w * w)
    dn, de, dd = offset_ned
    cos_lat = math.cos(lat)
    dlon = de / ((r_n + height) * cos_lat) if cos_lat > 1e-12 else 0.0
    return (lat_deg + math.degrees(dn / (r_m + height)), lon_deg + math.degrees(dlon),
            height - dd)


class _Active:
    """A fault in effect on one sensor: the fault, its Generator and its held sample."""

    __slots__ = ('fault', 'rng', 'held')

    def __init__(self, fault, rng, held):
        self.fault = fault
        self.rng = rng
        self.held = held


class SensorFaults:
    """
    The active sensor faults and what they do to samples (see the module docstring).

    ``start(fault, rng)`` puts a fault in effect (``rng``: a numpy Generator for noise and
    spikes, may be None for the other kinds); ``stop(fault_id)`` ends it; ``apply(sample)``
    returns the sample as the faulty sensor outputs it, or None (no sample).
    """

    def __init__(self):
        """Start with no fault in effect."""
        self._active = {t: [] for t in ('accel', 'gyro', 'baro', 'gnss', 'mag')}
        self._last = {}          # sample type -> the last sample output (for stuck)
        self.count = 0           # faults in effect

    def reset(self):
        """End every fault and forget the held samples (a new flight)."""
        for lst in self._active.values():
            lst.clear()
        self._last.clear()
        self.count = 0

    def start(self, fault, rng=None):
        """Put ``fault`` (a sensor Fault) in effect from the next sample on."""
        random = fault.kind == 'noise' or (
            fault.kind == 'spike' and fault.probability_per_sample < 1.0)
        if random and rng is None:
            raise ValueError(f'fault {fault.id!r} ({fault.kind}) needs a Generator')
        held = None
        if fault.kind == 'stuck':
            for typ, targets in _TARGET_OF.items():
                if fault.target in targets:
                    held = self._last.get(typ)
        self._active[fault.target].append(_Active(fault, rng, held))
        self.count += 1

    def stop(self, fault_id):
        """End the fault ``fault_id``; return True if it was in effect."""
        for lst in self._active.values():
            for i, a in enumerate(lst):
                if a.fault.id == fault_id:
                    del lst[i]
                    self.count -= 1
                    return True
        return False

    def active_ids(self):
        """Return the ids of the faults in effect, in the order they started per sensor."""
        return [a.fault.id for lst in self._active.values() for a in lst]

    def apply(self, sample):
        """Return ``sample`` with the faults in effect applied, or None (dropped)."""
        typ = type(sample)
        out = sample
        if self.count:
            for target in _TARGET_OF[typ]:
                for a in self._active[target]:
                    out = self._one(a, target, out)
                    if out is None:
                        return None
        self._last[typ] = out
        return out

    # ------------------------------------------------------------------ effects
    def _one(self, a, target, s):
        f = a.fault
        kind = f.kind
        if kind == 'off':
            return None
        if kind == 'stuck':
            if a.held is None:
                a.held = s
                return s
            return _stuck(target, s, a.held)
        if target == 'gnss' and not s.fix:
            return s
        if kind == 'bias':
            return _add(target, s, f.value)
        if kind == 'noise':
            n = 1 if target == 'baro' else 3
            return _add(target, s, tuple(f.sigma * x for x in a.rng.standard_normal(n)))
        if kind == 'spike':
            if f.probability_per_sample < 1.0 and not a.rng.random() < f.probability_per_sample:
                return s
            return _add(target, s, f.value)
        if kind == 'saturate':
            return _saturate(target, s, f)
        raise AssertionError(kind)


def _stuck(target, s, held):
    if target in _FIELD:
        name = _FIELD[target]
        kw = {name: getattr(held, name)}
        if target in _SAT_FLAG:
            kw[_SAT_FLAG[target]] = getattr(held, _SAT_FLAG[target])
        return dataclasses.replace(s, **kw)
    names = _BARO_HELD if target == 'baro' else _GNSS_HELD
    return dataclasses.replace(s, **{k: getattr(held, k) for k in names})


def _add(target, s, v):
    if target in _FIELD:
        name = _FIELD[target]
        x = getattr(s, name)
        return dataclasses.replace(s, **{name: (x[0] + v[0], x[1] + v[1], x[2] + v[2])})
    if target == 'baro':
        p = s.pressure + v[0]
        return dataclasses.replace(s, pressure=p, pressure_altitude=pressure_altitude(p))
    lat, lon, h = ned_offset_to_llh(s.lat, s.lon, s.height, v)
    return dataclasses.replace(s, lat=lat, lon=lon, height=h)


def _saturate(target, s, f):
    if target == 'baro':
        p = min(max(s.pressure, f.low), f.high)
        if p == s.pressure:
            return s
        return dataclasses.replace(s, pressure=p, pressure_altitude=pressure_altitude(p))
    name = _FIELD[target]
    x = getattr(s, name)
    lim = f.limit
    y = tuple(min(max(c, -lim), lim) for c in x)
    if y == tuple(x):
        return s
    kw = {name: y}
    if target in _SAT_FLAG:
        kw[_SAT_FLAG[target]] = True
    return dataclasses.replace(s, **kw)
