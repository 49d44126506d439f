"""
Sensor configuration: frozen dataclasses with documented defaults, validated once.

The YAML's ``sensors:`` mapping goes through ``SensorsConfig.from_mapping(mapping, source,
prefix='sensors')``; every key is optional (absent keys keep their defaults), unknown keys are
refused (a typo must not be silently ignored) and every bad value raises ``ConfigError``
naming the dotted key and the value. All quantities are SI: m, s, Hz, rad, Pa, T, degC only
for temperatures reported by parts. Scalar error figures apply to each axis of a triad
independently. ``docs/SENSORS.md`` explains the models and where the defaults come from.

Defaults resemble real parts:

- IMU: an ICM-42688-P / IIM-42653 class MEMS part at 1000 Hz, +-16 g, +-2000 deg/s, 16-bit;
  noise densities and bias correlation times are PX4's Gazebo IMU figures (conservative: they
  include vibration), bias figures follow PX4's Gazebo IMU plugin.
- Barometer: MS5611 at OSR 4096 (1.2 Pa RMS, 0.01 mbar = 1 Pa output step), 50 Hz.
- GNSS: a u-blox M8/M9 class receiver at 10 Hz, 0.1 s latency, CoCom limits 515 m/s, 18 km.
- Magnetometer: LIS2MDL / IIS2MDC class, 100 Hz, 0.3 uT RMS, 0.15 uT step, +-50 gauss; field
  of Noshiro, Japan (about 46 uT, declination -8 deg, inclination 49 deg).
"""
from collections.abc import Mapping
import dataclasses
from dataclasses import dataclass, field
import math
import numbers

from forrocket_ros.constants import DEG, G0
from forrocket_ros.core.state import Vec3
from forrocket_ros.errors import ConfigError
from forrocket_ros.sensors.noise import noise_variance

_ZERO3 = (0.0, 0.0, 0.0)


def _param(default, kind, unit, doc, **extra):
    """Return a dataclass field carrying its validation kind, unit and description."""
    meta = {'kind': kind, 'unit': unit, 'doc': doc}
    meta.update(extra)
    if isinstance(default, (int, float, bool, str, tuple)):
        return field(default=default, metadata=meta)
    return field(default_factory=lambda: default, metadata=meta)


@dataclass(frozen=True, slots=True)
class TriadConfig:
    """
    Error model of one three-axis part (accelerometer or gyro); ``u`` is its unit.

    ``u`` is m/s^2 for the accelerometer and rad/s for the gyro. Output per axis i:
    ``y_i = Q(sat((1 + s_i) x_i + b0_i + b_gm_i(t) + b_rw_i(t) + w_i))`` with ``s_i`` the scale
    factor error, ``b0_i`` the turn-on bias, ``b_gm`` a first-order Gauss-Markov bias, ``b_rw``
    a random walk and ``w`` white noise of standard deviation ``noise_density * sqrt(rate)``.
    """

    noise_density: float = _param(0.0, 'nonnegative', 'u/sqrt(Hz)',
                                  'white-noise density (angle/velocity random walk)')
    bias_sigma: float = _param(0.0, 'nonnegative', 'u',
                               'bias instability: steady-state sigma of the Gauss-Markov bias')
    bias_correlation_time: float = _param(1000.0, 'positive', 's',
                                          'correlation time of the Gauss-Markov bias')
    random_walk: float = _param(0.0, 'nonnegative', 'u/s/sqrt(Hz)',
                                'bias random-walk density (rate random walk)')
    turn_on_bias: Vec3 = _param(_ZERO3, 'vec3', 'u', 'fixed part of the turn-on bias')
    turn_on_bias_sigma: float = _param(0.0, 'nonnegative', 'u',
                                       'sigma of the turn-on bias drawn once per run')
    scale_factor: Vec3 = _param(_ZERO3, 'vec3', '-', 'fixed scale-factor error per axis')
    scale_factor_sigma: float = _param(0.0, 'nonnegative', '-',
                                       'sigma of the scale-factor error drawn once per run')
    full_scale: float = _param(math.inf, 'limit', 'u', 'output clipped to +-full_scale')
    resolution: float = _param(0.0, 'nonnegative', 'u', 'output step (LSB); 0 = none')


ACCEL_DEFAULT = TriadConfig(
    noise_density=6.4e-3,            # m/s^2/sqrt(Hz) (PX4 Gazebo IMU)
    bias_sigma=0.0735,               # m/s^2 = 0.006 m/s^3/sqrt(Hz) * sqrt(300 s / 2)
    bias_correlation_time=300.0,     # s (PX4 Gazebo IMU)
    random_walk=1.0e-4,              # m/s^3/sqrt(Hz) (assumed, small)
    turn_on_bias_sigma=0.196,        # m/s^2 = 20 mg (ICM-42688-P zero-g offset)
    scale_factor_sigma=0.005,        # 0.5 % (datasheet sensitivity tolerance)
    full_scale=16.0 * G0,                 # +-16 g [m/s^2]
    resolution=16.0 * G0 / 32768.0,  # 16-bit output [m/s^2]
)
GYRO_DEFAULT = TriadConfig(
    noise_density=8.7e-4,            # rad/s/sqrt(Hz) (PX4 Gazebo IMU)
    bias_sigma=8.7e-4,               # rad/s = 3.88e-5 rad/s^2/sqrt(Hz) * sqrt(1000 s / 2)
    bias_correlation_time=1000.0,    # s (PX4 Gazebo IMU)
    random_walk=1.0e-5,              # rad/s^2/sqrt(Hz) (assumed, small)
    turn_on_bias_sigma=0.5 * DEG,    # rad/s = 0.5 deg/s (ICM-42688-P zero-rate offset)
    scale_factor_sigma=0.005,        # 0.5 %
    full_scale=2000.0 * DEG,              # +-2000 deg/s [rad/s]
    resolution=2000.0 * DEG / 32768.0,  # 16-bit output [rad/s]
)


@dataclass(frozen=True, slots=True)
class ImuConfig:
    """Inertial measurement unit: accelerometer and gyro triads at the mounting point."""

    enabled: bool = _param(True, 'bool', '-', 'produce IMU samples')
    rate: float = _param(1000.0, 'positive', 'Hz', 'output data rate')
    lever_arm: Vec3 = _param(_ZERO3, 'vec3', 'm',
                             'IMU position relative to the CG, body FRD')
    temperature: float = _param(25.0, 'finite', 'degC', 'die temperature reported')
    impact_duration: float = _param(
        0.1, 'nonnegative', 's',
        'touchdown: the velocity change at landing felt as a half-sine pulse this long; 0 = none')
    accel: TriadConfig = _param(ACCEL_DEFAULT, 'section', '', 'accelerometer errors [m/s^2]')
    gyro: TriadConfig = _param(GYRO_DEFAULT, 'section', '', 'gyro errors [rad/s]')


@dataclass(frozen=True, slots=True)
class TransonicConfig:
    """
    Static-pressure error near Mach 1: ``dp = gain * q * f(M)``, f a raised cosine.

    ``f(M) = 0.5 (1 + cos(pi (M - mach) / half_width))`` for ``|M - mach| < half_width``,
    else 0: peak 1 at ``mach``, 0.5 at ``mach +- half_width / 2``, exactly zero outside.
    A positive gain makes the port over-read pressure (the altitude reads low), the
    signature that fires naive apogee detectors in the boost through Mach 1.
    """

    gain: float = _param(0.05, 'finite', '-',
                         'peak error as a fraction of the dynamic pressure q')
    mach: float = _param(1.0, 'positive', '-', 'Mach number of the peak')
    half_width: float = _param(0.1, 'positive', '-',
                               'half-width in Mach of the raised-cosine window')


@dataclass(frozen=True, slots=True)
class BaroConfig:
    """Static-pressure sensor (and its temperature channel)."""

    enabled: bool = _param(True, 'bool', '-', 'produce barometer samples')
    rate: float = _param(50.0, 'positive', 'Hz', 'output data rate')
    lever_arm: Vec3 = _param(_ZERO3, 'vec3', 'm',
                             'static port position relative to the CG, body FRD')
    noise: float = _param(1.2, 'nonnegative', 'Pa', 'RMS pressure noise per sample')
    resolution: float = _param(1.0, 'nonnegative', 'Pa', 'pressure output step; 0 = none')
    bias: float = _param(0.0, 'finite', 'Pa', 'fixed pressure offset')
    bias_sigma: float = _param(0.0, 'nonnegative', 'Pa',
                               'sigma of an offset drawn once per run')
    time_constant: float = _param(0.05, 'nonnegative', 's',
                                  'first-order lag of the port and bay; 0 = none')
    temperature_noise: float = _param(0.01, 'nonnegative', 'K', 'RMS temperature noise')
    temperature_resolution: float = _param(0.01, 'nonnegative', 'K',
                                           'temperature output step; 0 = none')
    transonic: TransonicConfig = _param(TransonicConfig(), 'section', '',
                                        'static-pressure error near Mach 1')


@dataclass(frozen=True, slots=True)
class GnssConfig:
    """Satellite navigation receiver."""

    enabled: bool = _param(True, 'bool', '-', 'produce GNSS samples')
    rate: float = _param(10.0, 'positive', 'Hz', 'fix (measurement) rate')
    latency: float = _param(0.1, 'nonnegative', 's', 'output delay: t_available = t + latency')
    lever_arm: Vec3 = _param(_ZERO3, 'vec3', 'm',
                             'antenna position relative to the CG, body FRD')
    horizontal_sigma: float = _param(1.5, 'nonnegative', 'm',
                                     'position noise per horizontal axis (north, east)')
    vertical_sigma: float = _param(3.0, 'nonnegative', 'm', 'position noise, vertical')
    velocity_sigma: float = _param(0.1, 'nonnegative', 'm/s', 'velocity noise per axis')
    position_correlation_time: float = _param(
        300.0, 'nonnegative', 's',
        'Gauss-Markov correlation of the position error (receivers: minutes); 0 = white')
    velocity_correlation_time: float = _param(
        0.0, 'nonnegative', 's', 'Gauss-Markov correlation of the velocity error; 0 = white')
    speed_limit: float = _param(515.0, 'limit', 'm/s', 'no fix above this 3D speed')
    altitude_limit: float = _param(18000.0, 'limit', 'm',
                                   'no fix above this ellipsoidal height')
    limit_logic: str = _param('or', 'choice', '-',
                              "'or': either limit stops the fix; 'and': both must be exceeded",
                              choices=('or', 'and'))
    reacquisition_time: float = _param(5.0, 'nonnegative', 's',
                                       'time from the limits clearing to the next fix')
    satellites: int = _param(12, 'count', '-', 'satellites used while in fix')


@dataclass(frozen=True, slots=True)
class MagConfig:
    """Three-axis magnetometer."""

    enabled: bool = _param(True, 'bool', '-', 'produce magnetometer samples')
    rate: float = _param(100.0, 'positive', 'Hz', 'output data rate')
    field_ned: Vec3 = _param((30.0e-6, -4.0e-6, 35.0e-6), 'vec3', 'T',
                             'local Earth field, north/east/down (default: Noshiro, Japan)')
    noise: float = _param(0.3e-6, 'nonnegative', 'T', 'RMS noise per axis and sample')
    hard_iron: Vec3 = _param(_ZERO3, 'vec3', 'T', 'fixed hard-iron bias, sensor frame FRD')
    hard_iron_sigma: float = _param(1.0e-6, 'nonnegative', 'T',
                                    'sigma of a hard-iron bias drawn once per run')
    resolution: float = _param(0.15e-6, 'nonnegative', 'T', 'output step; 0 = none')
    full_scale: float = _param(5.0e-3, 'limit', 'T', 'output clipped to +-full_scale')


@dataclass(frozen=True, slots=True)
class SensorsConfig:
    """All simulated sensors; each has its own rate and error model."""

    imu: ImuConfig = _param(ImuConfig(), 'section', '', 'inertial measurement unit')
    baro: BaroConfig = _param(BaroConfig(), 'section', '', 'barometer')
    gnss: GnssConfig = _param(GnssConfig(), 'section', '', 'GNSS receiver')
    mag: MagConfig = _param(MagConfig(), 'section', '', 'magnetometer')

    @classmethod
    def from_mapping(cls, mapping, source, prefix='sensors'):
        """
        Return a validated config from a (YAML) mapping; None or {} gives the defaults.

        Raises ``ConfigError(source, '<prefix>.<key>...', value, reason)`` for an unknown
        key, a value of the wrong type, a NaN or infinity where a finite number is needed, a
        negative rate or sigma, a vector that is not three numbers.
        """
        return _build(cls(), mapping, source, prefix)


def describe(config=None, prefix='sensors'):
    """Return rows ``(dotted_key, default, unit, description)`` for every leaf parameter."""
    config = SensorsConfig() if config is None else config
    rows = []
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        key = f'{prefix}.{f.name}'
        if f.metadata['kind'] == 'section':
            rows.extend(describe(value, key))
        else:
            rows.append((key, value, f.metadata['unit'], f.metadata['doc']))
    return rows


def noise_variances(config):
    """
    Return the per-sample noise variance of each sensor of a ``SensorsConfig``.

    White noise and quantisation (step q adds q^2 / 12); bias terms are not included. Keys:
    'accel' [m^2/s^4], 'gyro' [rad^2/s^2], 'mag' [T^2] per axis, 'pressure' [Pa^2],
    'temperature' [K^2] (the barometer's), for the covariance fields of ROS messages.
    """
    imu = config.imu
    root_rate = math.sqrt(imu.rate)
    baro = config.baro
    mag = config.mag
    return {
        'accel': noise_variance(imu.accel.noise_density * root_rate, imu.accel.resolution),
        'gyro': noise_variance(imu.gyro.noise_density * root_rate, imu.gyro.resolution),
        'mag': noise_variance(mag.noise, mag.resolution),
        'pressure': noise_variance(baro.noise, baro.resolution),
        'temperature': noise_variance(baro.temperature_noise, baro.temperature_resolution),
    }


# ------------------------------------------------------------------ validation


def _build(default, mapping, source, prefix):
    """Return ``default`` with the entries of ``mapping`` validated and applied."""
    if mapping is None:
        return default
    if not isinstance(mapping, Mapping):
        raise ConfigError(source, prefix, mapping, 'expected a mapping of keys to values')
    fields = {f.name: f for f in dataclasses.fields(default)}
    changes = {}
    for key, value in mapping.items():
        dotted = f'{prefix}.{key}'
        f = fields.get(key) if isinstance(key, str) else None
        if f is None:
            raise ConfigError(source, dotted, value,
                              'unknown key; expected one of: ' + ', '.join(fields))
        if f.metadata['kind'] == 'section':
            changes[key] = _build(getattr(default, key), value, source, dotted)
        else:
            changes[key] = _check(f.metadata, value, source, dotted)
    result = dataclasses.replace(default, **changes)
    _cross_check(result, source, prefix)
    return result


def _number(value, source, key):
    """Return value as a float if it is a real number (not a bool), else raise ConfigError."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        hint = ''
        if isinstance(value, str):
            hint = ' (YAML reads 1e-3 as text: write 1.0e-3)'
        raise ConfigError(source, key, value, 'expected a number' + hint)
    return float(value)


def _check(meta, value, source, key):
    """Validate one leaf value against its field's kind; return the normalised value."""
    kind = meta['kind']
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ConfigError(source, key, value, 'expected true or false')
        return value
    if kind == 'choice':
        if value not in meta['choices']:
            raise ConfigError(source, key, value,
                              'expected one of ' + ', '.join(map(repr, meta['choices'])))
        return value
    if kind == 'count':
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
            raise ConfigError(source, key, value, 'expected a whole number >= 0')
        return int(value)
    if kind == 'vec3':
        if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, '__len__') \
                or len(value) != 3:
            raise ConfigError(source, key, value, 'expected a list of three numbers')
        out = tuple(_number(v, source, key) for v in value)
        if not all(math.isfinite(v) for v in out):
            raise ConfigError(source, key, value, 'expected three finite numbers')
        return out
    x = _number(value, source, key)
    if math.isnan(x):
        raise ConfigError(source, key, value, 'NaN is not a value')
    if kind == 'limit':
        if not x > 0.0:
            raise ConfigError(source, key, value, 'expected a number > 0 (.inf for no limit)')
        return x
    if math.isinf(x):
        raise ConfigError(source, key, value, 'expected a finite number')
    if kind == 'positive' and not x > 0.0:
        raise ConfigError(source, key, value, 'expected a number > 0')
    if kind == 'nonnegative' and x < 0.0:
        raise ConfigError(source, key, value, 'expected a number >= 0')
    return x


def _cross_check(config, source, prefix):
    """Reject combinations no part can have (an output step as large as the full scale)."""
    names = {f.name for f in dataclasses.fields(config)}
    if {'full_scale', 'resolution'} <= names and config.resolution >= config.full_scale:
        raise ConfigError(source, f'{prefix}.resolution', config.resolution,
                          f'must be smaller than the full scale {config.full_scale!r}')
