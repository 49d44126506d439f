"""
Pad readings with a real Flight (the bundled default rocket resting on its launcher).

Oracles independent of the package: ambiance (1976 atmosphere), pymap3d (WGS84), Somigliana's
normal gravity. Tolerances from the default error model and the sample counts, stated below.
"""
import dataclasses
import math

import ambiance
from forrocket_ros.config.loader import default_config_path, load_config
from forrocket_ros.core.flight import Flight
from forrocket_ros.core.frames import mat_t_vec
from forrocket_ros.sensors import (BaroSample, GnssSample, ImuSample, MagSample, SensorsConfig,
                                   SensorSuite)
import numpy as np
import pymap3d
import pytest


@pytest.fixture(scope='module')
def pad_run():
    """Return (config, truth at the end, samples) of 4 s on the pad with the default sensors."""
    config = load_config(default_config_path())
    flight = Flight(config, ignition_time=None)
    suite = SensorSuite(config.sensors, np.random.default_rng(2024))
    samples = []
    while suite.next_time() <= 4.0:
        flight.advance_to(suite.next_time())
        samples.extend(suite.sample(flight.truth()))
    return config, flight.truth(), samples


def normal_gravity(lat, h):
    """Return WGS84 normal gravity [m/s^2] (Somigliana, free-air term) at lat [rad], h [m]."""
    s2 = math.sin(lat) ** 2
    return (9.7803253359 * (1 + 0.00193185265241 * s2) / math.sqrt(1 - 0.00669437999013 * s2)
            - 3.086e-6 * h)


def test_pad_accelerometer_reads_plus_g_upward(pad_run):
    # The mean over 4 s (4001 samples) differs from the truth by the default turn-on and
    # Gauss-Markov biases and scale factor: sigma = sqrt(0.196^2 + 0.0735^2 + (0.005 g)^2)
    # = 0.215 m/s^2 per axis; 5 sigma = 1.1 m/s^2. The truth's own specific force is checked
    # against normal gravity to 0.03 m/s^2 (central gravity vs the normal-gravity formula).
    config, truth, samples = pad_run
    imu = [s for s in samples if isinstance(s, ImuSample)]
    assert len(imu) == 4001 and not any(s.accel_saturated or s.gyro_saturated for s in imu)
    g = normal_gravity(truth.lat, truth.height)
    assert math.sqrt(sum(f * f for f in truth.specific_force_b)) == pytest.approx(g, abs=0.03)
    mean = tuple(np.mean([s.accel for s in imu], axis=0))
    up = mat_t_vec(truth.dcm_bn, mean)           # NED
    assert -up[2] == pytest.approx(g, abs=1.1)
    # nose axis: g sin(elevation) on the launcher
    assert mean[0] == pytest.approx(g * math.sin(config.launch.elevation), abs=1.1)
    # and with a bias-free IMU the same mean is within 6 standard errors of white noise
    # (0.2 / sqrt(4001) = 0.0032 m/s^2) of the truth: 0.02 m/s^2
    quiet = SensorsConfig.from_mapping({'imu': {'accel': {
        'bias_sigma': 0.0, 'random_walk': 0.0, 'turn_on_bias_sigma': 0.0,
        'scale_factor_sigma': 0.0}}}, 'test')
    suite = SensorSuite(quiet, np.random.default_rng(1))
    acc = []
    while suite.next_time() <= 4.0:
        out = suite.sample(dataclasses.replace(truth, t=suite.next_time()))
        acc += [s.accel for s in out if isinstance(s, ImuSample)]
    up = mat_t_vec(truth.dcm_bn, tuple(np.mean(acc, axis=0)))
    assert -up[2] == pytest.approx(g, abs=0.03 + 0.02)
    assert math.hypot(up[0], up[1]) < 0.02 + 0.02


def test_pad_gyro_reads_earth_rate_plus_bias(pad_run):
    # At rest the gyro truth is the Earth's rotation (7.29e-5 rad/s); the reading's mean is
    # within the default turn-on sigma (8.7e-3 rad/s) times 5 of it.
    _, truth, samples = pad_run
    assert math.sqrt(sum(w * w for w in truth.omega_b)) == pytest.approx(7.2921e-5, rel=1e-3)
    gyro = np.mean([s.gyro for s in samples if isinstance(s, ImuSample)], axis=0)
    assert np.all(np.abs(gyro - np.array(truth.omega_b)) < 5 * 8.73e-3)


def test_pad_pressure_is_the_standard_atmosphere(pad_run):
    # 201 samples of 1.23 Pa total noise: mean standard error 0.087 Pa; tolerance 0.6 Pa
    # (6 sigma + the 0.03 Pa oracle difference). Noise-free lag: steady on the pad.
    _, truth, samples = pad_run
    baro = [s for s in samples if isinstance(s, BaroSample)]
    assert len(baro) == 201
    expect = float(ambiance.Atmosphere(truth.height).pressure[0])
    assert np.mean([s.pressure for s in baro]) == pytest.approx(expect, abs=0.6)
    assert np.mean([s.pressure_altitude for s in baro]) == pytest.approx(truth.height, abs=0.06)


def test_pad_gnss_position_is_the_pad(pad_run):
    # 40 fixes released by 4 s (t = 0 .. 3.9 s). The default position error is Gauss-Markov
    # with tau = 300 s: over 4 s it is one draw of sigma 1.5 m per horizontal axis, 3 m
    # vertically (tolerance 5 sigma: 7.5 m / 15 m) that moves little: the spread over the 40
    # fixes is about sigma sqrt(4 s / 300 s) = 0.17 m / 0.35 m (tolerance 0.6 m / 1.2 m).
    config, truth, samples = pad_run
    gnss = [s for s in samples if isinstance(s, GnssSample)]
    assert len(gnss) == 40 and all(s.fix for s in gnss)
    launch = config.launch
    ned = np.array([pymap3d.geodetic2ned(s.lat, s.lon, s.height, math.degrees(launch.latitude),
                                         math.degrees(launch.longitude), launch.height)
                    for s in gnss])
    mean = ned.mean(axis=0)
    assert math.hypot(mean[0], mean[1]) < 7.5
    assert abs(mean[2]) < 15.0
    spread = ned.std(axis=0)
    assert spread[0] < 0.6 and spread[1] < 0.6 and spread[2] < 1.2, spread
    assert all(s.t_available == pytest.approx(s.t + 0.1) for s in gnss)


def test_pad_magnetometer_magnitude(pad_run):
    # |B| is preserved by the rotation; the mean over 401 samples is within the hard-iron
    # sigma (1 uT) times 5 of the configured 46.3 uT.
    _, _, samples = pad_run
    mag = np.mean([s.field for s in samples if isinstance(s, MagSample)], axis=0)
    assert np.linalg.norm(mag) == pytest.approx(46.3e-6, abs=5e-6)
