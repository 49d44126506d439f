"""
Barometer: pad pressure, noise, LSB, lag, port height and the transonic error.

Oracle: ``ambiance`` (an independent implementation of the 1976 standard; it agrees with the
package's ``us1976`` within 0.03 Pa below 18 km). Statistical tolerances are stated per check.
"""
import dataclasses
import math

import ambiance
from forrocket_ros.core.atmosphere import pressure_altitude, us1976
from forrocket_ros.core.frames import euler321_to_dcm
from forrocket_ros.sensors.baro import Barometer, transonic_window
from forrocket_ros.sensors.config import BaroConfig, TransonicConfig
from forrocket_ros.sensors.kinematics import kinematic_truth
import numpy as np
import pytest

PAD_LAT = math.radians(40.2420)
PAD_LON = math.radians(140.0100)
PAD_H = 20.0
NOSE_UP = euler321_to_dcm(0.0, math.pi / 2.0, 0.0)
IDEAL = BaroConfig(noise=0.0, resolution=0.0, time_constant=0.0, temperature_noise=0.0,
                   temperature_resolution=0.0, transonic=TransonicConfig(gain=0.0))


def truth_at(t=0.0, height=PAD_H, mach=0.0, **kw):
    """Return a Truth climbing vertically (nose up) at the given Mach number and height."""
    a = us1976(height).sound_speed
    kw.setdefault('dcm_bn', NOSE_UP)
    return kinematic_truth(t, PAD_LAT, PAD_LON, height, v_ned=(0.0, 0.0, -mach * a), **kw)


def run(config, truths, seed=1):
    """Return the samples of a barometer fed the given truths in order."""
    baro = Barometer(config, np.random.default_rng(seed))
    return [baro.sample(tr) for tr in truths]


def series(truth, rate, n):
    """Return n copies of truth at the instants k / rate."""
    return [dataclasses.replace(truth, t=k / rate) for k in range(n)]


def test_pad_pressure_is_the_standard_atmosphere_within_noise():
    # Defaults (MS5611-like: 1.2 Pa RMS, 1 Pa LSB). 400 samples: the mean's standard error
    # is sqrt(1.2^2 + 1/12) / 20 = 0.06 Pa; tolerance 0.4 Pa (6 sigma + 0.03 Pa oracle).
    samples = run(BaroConfig(), series(truth_at(), 50.0, 400))
    p = np.array([s.pressure for s in samples])
    expect = float(ambiance.Atmosphere(PAD_H).pressure[0])
    assert np.mean(p) == pytest.approx(expect, abs=0.4)
    # the spread is the configured noise plus quantisation: sigma = 1.23 Pa; 400 samples give
    # a relative standard error of 3.5 %: tolerance 20 %
    assert np.std(p) == pytest.approx(math.sqrt(1.2 ** 2 + 1 / 12), rel=0.20)
    assert samples[0].pressure_variance == pytest.approx(1.2 ** 2 + 1 / 12, rel=1e-12)
    # temperature in degC: 1976 value at the pad (15.0 - 0.0065 * 20 degC), noise 0.01 K
    t_c = np.mean([s.temperature for s in samples])
    assert t_c == pytest.approx(float(ambiance.Atmosphere(PAD_H).temperature_in_celsius[0]),
                                abs=0.01)
    # altitude from pressure: the 1976 inverse of each reported pressure, near the pad height
    # (1 Pa is ~0.083 m there): mean within 0.4 Pa * 0.083 m/Pa + rounding = 0.05 m
    alt = np.array([s.pressure_altitude for s in samples])
    assert np.mean(alt) == pytest.approx(PAD_H, abs=0.05)
    assert all(s.pressure_altitude == pressure_altitude(s.pressure) for s in samples)


@pytest.mark.parametrize('height', [-100.0, 0.0, 1500.0, 11000.0, 25000.0, 50000.0])
def test_noise_free_pressure_matches_oracle_at_heights(height):
    # ambiance and us1976 agree within 0.03 Pa up to 18 km and 1e-6 relative above
    sample = run(IDEAL, [truth_at(height=height)])[0]
    oracle = ambiance.Atmosphere(height)
    assert sample.pressure == pytest.approx(float(oracle.pressure[0]), rel=1e-6, abs=0.05)
    assert sample.temperature == pytest.approx(float(oracle.temperature_in_celsius[0]),
                                               abs=1e-9)
    assert sample.pressure_altitude == pytest.approx(height, abs=1e-6)


def test_port_height_from_the_lever_arm():
    # Nose up, port 1 m toward the nose from the CG: the port is 1 m higher than the CG; a
    # port 1 m to the right (body y) is level with it. Noise-free: exact.
    up = run(dataclasses.replace(IDEAL, lever_arm=(1.0, 0.0, 0.0)), [truth_at()])[0]
    assert up.pressure == pytest.approx(us1976(PAD_H + 1.0).pressure, abs=1e-9)
    side = run(dataclasses.replace(IDEAL, lever_arm=(0.0, 1.0, 0.0)), [truth_at()])[0]
    assert side.pressure == pytest.approx(us1976(PAD_H).pressure, abs=1e-9)
    level = euler321_to_dcm(0.3, 0.0, 0.0)  # horizontal nose: +x is level, +z (down) is lower
    down = run(dataclasses.replace(IDEAL, lever_arm=(5.0, 0.0, 2.0)),
               [truth_at(dcm_bn=level)])[0]
    assert down.pressure == pytest.approx(us1976(PAD_H - 2.0).pressure, abs=1e-9)


def test_quantisation_and_noise_sigma():
    # LSB 1 Pa: every pressure is a whole number of pascals. Noise 5 Pa with no LSB: 5000
    # samples, relative standard error of the sigma 1 %: tolerance 5 %.
    samples = run(dataclasses.replace(IDEAL, resolution=1.0, noise=3.0),
                  series(truth_at(), 50.0, 200))
    assert all(s.pressure == round(s.pressure) for s in samples)
    samples = run(dataclasses.replace(IDEAL, noise=5.0), series(truth_at(), 50.0, 5000))
    p = np.array([s.pressure for s in samples])
    assert np.std(p) == pytest.approx(5.0, rel=0.05)
    assert samples[0].pressure_variance == pytest.approx(25.0)


def test_first_order_lag_step_response():
    # A pressure step (the vehicle jumps from the pad to 100 m at t = 0.02 s): after one time
    # constant the reading has moved 1 - 1/e of the way, after five 99.3 % (noise-free, exact
    # discretisation, so to rounding).
    tau = 0.1
    rate = 100.0
    config = dataclasses.replace(IDEAL, time_constant=tau, rate=rate)
    truths = [truth_at(t=0.0)] + [truth_at(t=k / rate, height=PAD_H + 100.0)
                                  for k in range(1, 60)]
    samples = run(config, truths)
    p0 = us1976(PAD_H).pressure
    p1 = us1976(PAD_H + 100.0).pressure
    assert samples[0].pressure == pytest.approx(p0, abs=1e-9)     # no start-up transient
    frac = [(p0 - s.pressure) / (p0 - p1) for s in samples]
    for k in (1, 10, 50):
        assert frac[k] == pytest.approx(1.0 - math.exp(-k / rate / tau), abs=1e-9)


@pytest.mark.parametrize('mach, weight', [
    (0.5, 0.0), (0.85, 0.0), (0.9, 0.0), (0.95, 0.5), (1.0, 1.0), (1.05, 0.5), (1.1, 0.0),
    (1.5, 0.0), (2.0, 0.0),
])
def test_transonic_error_present_near_mach_1_only(mach, weight):
    # Default shape: gain 0.05, raised cosine about Mach 1 with half-width 0.1. With the
    # default noise and LSB, 200 samples at a steady state: standard error 0.09 Pa;
    # tolerance 1 Pa + 1e-6 of the expected error.
    height = 2000.0
    samples = run(BaroConfig(), series(truth_at(height=height, mach=mach), 50.0, 200))
    truth = truth_at(height=height, mach=mach)
    error = np.mean([s.pressure for s in samples]) - us1976(height).pressure
    expect = 0.05 * truth.dynamic_pressure * weight
    assert transonic_window(mach, 1.0, 0.1) == pytest.approx(weight, abs=1e-12)
    assert error == pytest.approx(expect, abs=1.0 + 1e-6 * expect)
    if weight == 1.0:
        assert error > 1000.0     # ~2.8 kPa at Mach 1, 2 km: ~250 m of false altitude


def naive_apogee_time(samples, drop=10.0):
    """Return the time a naive detector calls apogee: altitude `drop` m below its maximum."""
    best = -math.inf
    for s in samples:
        best = max(best, s.pressure_altitude)
        if s.pressure_altitude < best - drop:
            return s.t
    return None


def test_transonic_spike_fools_a_naive_apogee_detector():
    # Boost through Mach 1: vertical climb from 250 m/s at 100 m/s^2 (10 g) for 3 s, baro at
    # 50 Hz with the default error model. The port over-reads near Mach 1, the altitude from
    # pressure falls by more than 10 m while the vehicle climbs at ~330 m/s, and a detector that
    # calls apogee on a 10 m drop fires there. Without the transonic error (gain 0) the same
    # flight never triggers it (noise 1.2 Pa ~ 0.1 m).
    def truths():
        h0, v0, acc = 1000.0, 250.0, 100.0
        out = []
        for k in range(150):
            t = k / 50.0
            h = h0 + v0 * t + 0.5 * acc * t * t
            v = v0 + acc * t
            out.append(kinematic_truth(t, PAD_LAT, PAD_LON, h, v_ned=(0.0, 0.0, -v),
                                       dcm_bn=NOSE_UP, accel_ned=(0.0, 0.0, -acc)))
        return out
    flight = truths()
    fooled = naive_apogee_time(run(BaroConfig(), flight))
    assert fooled is not None
    at = flight[int(round(fooled * 50.0))]
    assert 0.9 < at.mach < 1.1
    assert -at.v_ned[2] > 300.0      # still climbing fast
    clean = dataclasses.replace(BaroConfig(), transonic=TransonicConfig(gain=0.0))
    assert naive_apogee_time(run(clean, flight)) is None


def test_transonic_shape_is_configurable():
    cfg = dataclasses.replace(IDEAL, transonic=TransonicConfig(gain=-0.02, mach=0.9,
                                                               half_width=0.2))
    truth = truth_at(height=500.0, mach=0.9)
    sample = run(cfg, [truth])[0]
    assert sample.pressure - us1976(500.0).pressure == pytest.approx(
        -0.02 * truth.dynamic_pressure, rel=1e-9)
    assert transonic_window(1.1, 0.9, 0.2) == 0.0
    assert transonic_window(0.8, 0.9, 0.2) == pytest.approx(0.5)
