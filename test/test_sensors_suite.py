"""SensorSuite: schedules, GNSS release, repeatability from the one injected Generator."""
import dataclasses
import math

from forrocket_ros.core.frames import euler321_to_dcm
from forrocket_ros.sensors import (BaroSample, GnssSample, ImuSample, MagSample, SensorsConfig,
                                   SensorSuite)
from forrocket_ros.sensors.kinematics import kinematic_truth
import numpy as np
import pytest

PAD_LAT = math.radians(40.2420)
PAD_LON = math.radians(140.0100)


def truth_at(t):
    """Return a Truth of a vehicle climbing at 50 m/s^2 and rolling at 2 rad/s (t [s])."""
    return kinematic_truth(t, PAD_LAT, PAD_LON, 20.0 + 25.0 * t * t,
                           v_ned=(0.0, 0.0, -50.0 * t), accel_ned=(0.0, 0.0, -50.0),
                           dcm_bn=euler321_to_dcm(0.0, math.radians(85.0), 2.0 * t),
                           omega_b=(2.0, 0.0, 0.0))


def drive(suite, t_end):
    """Drive the suite by next_time() up to t_end [s]; return (call times, samples per call)."""
    calls = []
    while True:
        t = suite.next_time()
        if t > t_end:
            return calls
        out = suite.sample(truth_at(t))
        assert suite.next_time() > t        # the Simulation loop relies on this
        calls.append((t, out))


def flat(calls):
    """Return all samples of drive() in order."""
    return [s for _, out in calls for s in out]


def test_each_sensor_on_its_own_schedule():
    # Defaults: IMU 1000 Hz, baro 50 Hz, mag 100 Hz, GNSS 10 Hz with 0.1 s latency. Over
    # [0, 1] s: instants k / rate inclusive of both ends; GNSS measured at 0.0 .. 1.0 but only
    # those with t_available <= 1 s are out.
    calls = drive(SensorSuite(SensorsConfig(), np.random.default_rng(0)), 1.0)
    samples = flat(calls)
    by_type = {cls: [s for s in samples if isinstance(s, cls)]
               for cls in (ImuSample, BaroSample, MagSample, GnssSample)}
    for cls, rate, count in ((ImuSample, 1000.0, 1001), (BaroSample, 50.0, 51),
                             (MagSample, 100.0, 101), (GnssSample, 10.0, 10)):
        got = by_type[cls]
        assert len(got) == count
        assert [s.t for s in got] == pytest.approx([k / rate for k in range(count)],
                                                   abs=1e-12)
    # a GNSS sample comes out in the call at its t_available, not before
    for t, out in calls:
        for s in out:
            if isinstance(s, GnssSample):
                assert s.t_available == pytest.approx(s.t + 0.1)
                assert t == pytest.approx(s.t_available, abs=1e-9)
            else:
                assert s.t == t
    # the call times are exactly the IMU instants (every other instant coincides with one)
    assert len(calls) == 1001


def test_same_seed_same_samples_different_seed_different():
    def record(seed, config=SensorsConfig()):
        return [repr(s) for s in flat(drive(SensorSuite(config, np.random.default_rng(seed)),
                                            0.5))]
    a = record(42)
    assert a == record(42)
    b = record(43)
    assert len(a) == len(b) and a != b
    # sample by sample, every sensor differs between seeds
    assert sum(x != y for x, y in zip(a, b)) > 0.95 * len(a)
    # the sensors draw from their own streams: changing the barometer rate leaves the IMU,
    # magnetometer and GNSS samples unchanged
    cfg = SensorsConfig()
    cfg = dataclasses.replace(cfg, baro=dataclasses.replace(cfg.baro, rate=20.0))
    others = [s for s in record(42, cfg) if not s.startswith('BaroSample')]
    assert others == [s for s in a if not s.startswith('BaroSample')]


def test_reset_replays_the_run():
    suite = SensorSuite(SensorsConfig(), np.random.default_rng(7))
    first = [repr(s) for s in flat(drive(suite, 0.3))]
    suite.reset()
    assert suite.next_time() == 0.0
    assert [repr(s) for s in flat(drive(suite, 0.3))] == first


def test_disabled_sensors_and_bad_generator():
    cfg = SensorsConfig.from_mapping({'imu': {'enabled': False}, 'gnss': {'enabled': False}},
                                     'test')
    samples = flat(drive(SensorSuite(cfg, np.random.default_rng(0)), 0.1))
    assert {type(s) for s in samples} == {BaroSample, MagSample}
    off = {k: {'enabled': False} for k in ('imu', 'baro', 'gnss', 'mag')}
    cfg = SensorsConfig.from_mapping(off, 'test')
    assert SensorSuite(cfg, np.random.default_rng(0)).next_time() == math.inf
    with pytest.raises(TypeError, match='Generator'):
        SensorSuite(SensorsConfig(), 42)


def test_start_time_and_variances():
    suite = SensorSuite(SensorsConfig(), np.random.default_rng(0), t0=5.0)
    assert suite.next_time() == 5.0
    v = suite.variances()
    assert v['accel'] == pytest.approx(6.4e-3 ** 2 * 1000 + (16 * 9.80665 / 32768) ** 2 / 12)
    assert v['gyro'] == pytest.approx(8.7e-4 ** 2 * 1000 + (2000 * math.pi / 180 / 32768) ** 2
                                      / 12)
    assert v['pressure'] == pytest.approx(1.2 ** 2 + 1.0 / 12)
