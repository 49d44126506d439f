"""Magnetometer: the configured field rotated by C^BN, hard-iron bias, noise, LSB, range."""
import dataclasses
import math

from forrocket_ros.core.frames import euler321_to_dcm
from forrocket_ros.sensors.config import MagConfig
from forrocket_ros.sensors.kinematics import kinematic_truth
from forrocket_ros.sensors.mag import Magnetometer
import numpy as np
import pytest

PAD_LAT = math.radians(40.2420)
PAD_LON = math.radians(140.0100)
IDEAL = MagConfig(noise=0.0, hard_iron_sigma=0.0, resolution=0.0)
FIELD = (30.0e-6, -4.0e-6, 35.0e-6)


def run(config, truths, seed=1):
    """Return the samples of a magnetometer fed the truths in order."""
    mag = Magnetometer(config, np.random.default_rng(seed))
    return [mag.sample(tr) for tr in truths]


def attitude(psi, theta, phi, t=0.0):
    """Return a Truth at the pad with the given 3-2-1 Euler angles [rad]."""
    return kinematic_truth(t, PAD_LAT, PAD_LON, 20.0, dcm_bn=euler321_to_dcm(psi, theta, phi))


@pytest.mark.parametrize('psi, theta, phi, expect', [
    (0.0, 0.0, 0.0, FIELD),                                # level, nose north: NED = FRD
    (math.pi / 2, 0.0, 0.0, (-4.0e-6, -30.0e-6, 35.0e-6)),  # nose east
    (0.0, math.pi / 2, 0.0, (-35.0e-6, -4.0e-6, 30.0e-6)),  # nose up (x up, y east, z north)
    (0.0, 0.0, math.pi, (30.0e-6, 4.0e-6, -35.0e-6)),      # inverted
])
def test_field_rotated_into_the_sensor_frame(psi, theta, phi, expect):
    # Noise-free, exact to rounding (1e-18 T); the magnitude is preserved.
    s = run(IDEAL, [attitude(psi, theta, phi)])[0]
    assert s.field == pytest.approx(expect, abs=1e-18)
    assert math.sqrt(sum(b * b for b in s.field)) == pytest.approx(
        math.sqrt(sum(b * b for b in FIELD)), rel=1e-12)


def test_noise_bias_and_lsb():
    # Noise 0.3 uT with a fixed hard-iron bias: 5000 samples, sigma relative standard error
    # 1 %: within 5 %; mean (standard error 4 nT) within 0.03 uT of field + bias.
    bias = (1.0e-6, -2.0e-6, 0.5e-6)
    cfg = dataclasses.replace(IDEAL, noise=0.3e-6, hard_iron=bias)
    truths = [attitude(0.0, 0.0, 0.0, t=k / 100.0) for k in range(5000)]
    b = np.array([s.field for s in run(cfg, truths)])
    assert np.std(b, axis=0) == pytest.approx([0.3e-6] * 3, rel=0.05)
    assert np.mean(b, axis=0) == pytest.approx(np.add(FIELD, bias), abs=0.03e-6)
    # the part drawn once per run: 300 runs x 3 axes, sigma within 12 % (2.4 % std error)
    cfg = dataclasses.replace(IDEAL, hard_iron_sigma=2.0e-6)
    draws = [np.subtract(run(cfg, truths[:2], seed=k)[1].field, FIELD) for k in range(300)]
    assert np.std(draws) == pytest.approx(2.0e-6, rel=0.12)
    # LSB and range
    cfg = dataclasses.replace(IDEAL, resolution=0.15e-6, full_scale=32.0e-6)
    s = run(cfg, [attitude(0.0, 0.0, 0.0)])[0]
    codes = np.array(s.field[:2]) / 0.15e-6      # whole LSBs on the unclipped axes
    assert np.allclose(codes, np.round(codes), atol=1e-9, rtol=0)
    assert s.field[2] == 32.0e-6      # 35 uT clipped at the 32 uT full scale


def test_default_field_is_noshiro_like():
    # About 46 uT, declination -8 deg, inclination 49 deg (IGRF at Noshiro, rounded)
    n, e, d = MagConfig().field_ned
    assert math.degrees(math.atan2(e, n)) == pytest.approx(-7.6, abs=1.0)
    assert math.degrees(math.atan2(d, math.hypot(n, e))) == pytest.approx(49.0, abs=1.5)
