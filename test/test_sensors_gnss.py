"""
GNSS receiver: pad position (pymap3d oracle), noise, latency, CoCom limits, reacquisition.

Positions are compared in metres in the pad's NED frame with ``pymap3d.geodetic2ned`` (an
independent WGS84 implementation). Statistical tolerances are stated per check.
"""
import dataclasses
import math

from forrocket_ros.core.frames import euler321_to_dcm
from forrocket_ros.sensors.config import GnssConfig
from forrocket_ros.sensors.gnss import Gnss
from forrocket_ros.sensors.kinematics import kinematic_truth
import numpy as np
import pymap3d
import pytest

PAD_LAT_DEG = 40.2420
PAD_LON_DEG = 140.0100
PAD_LAT = math.radians(PAD_LAT_DEG)
PAD_LON = math.radians(PAD_LON_DEG)
PAD_H = 20.0
NOSE_UP = euler321_to_dcm(0.0, math.pi / 2.0, 0.0)
IDEAL = GnssConfig(horizontal_sigma=0.0, vertical_sigma=0.0, velocity_sigma=0.0)


def pad_truth(t=0.0, **kw):
    """Return a Truth at rest on the pad, nose up."""
    kw.setdefault('dcm_bn', NOSE_UP)
    return kinematic_truth(t, PAD_LAT, PAD_LON, PAD_H, **kw)


def measure_all(config, truths, seed=1):
    """Measure every truth in order and return all samples (released at any time)."""
    gnss = Gnss(config, np.random.default_rng(seed))
    for tr in truths:
        gnss.measure(tr)
    return gnss.release(math.inf)


def ned_of(sample):
    """Return the sample's position in pad NED [m] (pymap3d oracle)."""
    return np.array(pymap3d.geodetic2ned(sample.lat, sample.lon, sample.height,
                                         PAD_LAT_DEG, PAD_LON_DEG, PAD_H))


def test_pad_position_within_noise_and_covariance():
    # White position error (1.5 m horizontal, 3 m vertical per axis; the default sigmas with
    # position_correlation_time 0). 2000 epochs: mean standard errors 0.034 m / 0.067 m,
    # tolerance 0.25 m / 0.4 m (6-7 sigma); per-axis sigma (relative standard error 1.6 %)
    # within 8 %.
    truths = [pad_truth(t=k / 10.0) for k in range(2000)]
    white = dataclasses.replace(GnssConfig(), position_correlation_time=0.0)
    samples = measure_all(white, truths)
    assert all(s.fix for s in samples)
    ned = np.array([ned_of(s) for s in samples])
    assert np.abs(np.mean(ned[:, :2], axis=0)).max() < 0.25
    assert abs(np.mean(ned[:, 2])) < 0.4
    assert np.std(ned, axis=0) == pytest.approx([1.5, 1.5, 3.0], rel=0.08)
    vel = np.array([s.vel_ned for s in samples])
    assert np.std(vel, axis=0) == pytest.approx([0.1] * 3, rel=0.08)
    s = samples[0]
    assert s.position_covariance_enu == (2.25, 0.0, 0.0, 0.0, 2.25, 0.0, 0.0, 0.0, 9.0)
    assert (s.h_acc, s.v_acc, s.speed_acc, s.satellites) == (1.5, 3.0, 0.1, 12)


def test_antenna_lever_arm_noise_free():
    # Nose up, antenna 2 m toward the nose and 0.1 m to the right: it is 2 m above the CG and
    # 0.1 m away horizontally in the direction of body +y, which with psi = 0 nose up is east.
    # Spinning about the nose at 3 rad/s adds omega x r = 0.3 m/s along body z, which nose up
    # (psi = 0) points north. Noise-free: to 1 mm / 1e-9 m/s.
    cfg = dataclasses.replace(IDEAL, lever_arm=(2.0, 0.1, 0.0))
    truth = pad_truth(omega_b=(3.0, 0.0, 0.0))
    s = measure_all(cfg, [truth])[0]
    c_nb = np.array(truth.dcm_bn).T
    expect = c_nb @ np.array([2.0, 0.1, 0.0])
    assert ned_of(s) == pytest.approx(expect, abs=1e-3)
    assert expect == pytest.approx([0.0, 0.1, -2.0], abs=1e-12)
    v_expect = c_nb @ np.cross([3.0, 0.0, 0.0], [2.0, 0.1, 0.0])
    assert v_expect == pytest.approx([0.3, 0.0, 0.0], abs=1e-12)
    assert s.vel_ned == pytest.approx(v_expect, abs=1e-9)


def test_latency_and_release():
    cfg = dataclasses.replace(GnssConfig(), latency=0.12, rate=5.0)
    gnss = Gnss(cfg, np.random.default_rng(0))
    gnss.measure(pad_truth(t=0.0))
    assert gnss.release(0.1199) == []
    assert gnss.next_release == pytest.approx(0.12)
    gnss.measure(pad_truth(t=0.2))
    out = gnss.release(0.12)
    assert [s.t for s in out] == [0.0]
    assert out[0].t_available == pytest.approx(0.12)
    assert gnss.next_time == pytest.approx(0.4)
    assert [s.t for s in gnss.release(0.32)] == [0.2]


def trajectory(speeds, heights, rate=10.0):
    """Return truths at k / rate climbing vertically with the given speeds and heights."""
    return [kinematic_truth(k / rate, PAD_LAT, PAD_LON, h, v_ned=(0.0, 0.0, -v),
                            dcm_bn=NOSE_UP) for k, (v, h) in enumerate(zip(speeds, heights))]


@pytest.mark.parametrize('limit', ['speed', 'altitude'])
def test_no_fix_beyond_cocom_limits_and_reacquisition(limit):
    # Speed (or height) ramps through the limit and back. No fix at every epoch beyond it;
    # the fix returns at the first epoch >= reacquisition_time after the first clear epoch.
    cfg = dataclasses.replace(GnssConfig(), reacquisition_time=2.0)
    n = 200
    t = np.arange(n) / 10.0
    ramp = 1.0 - np.abs(t - 10.0) / 10.0          # 0 -> 1 (t = 10 s) -> 0
    if limit == 'speed':
        speeds = 300.0 + 300.0 * ramp                # peaks at 600 m/s at 2 km
        heights = np.full(n, 2000.0)
        over = speeds > 515.0
    else:
        speeds = np.full(n, 100.0)
        heights = 10000.0 + 12000.0 * ramp           # peaks at 22 km at 100 m/s
        over = heights > 18000.0
    samples = measure_all(cfg, trajectory(speeds, heights))
    fix = np.array([s.fix for s in samples])
    first_over = int(np.argmax(over))
    first_clear = first_over + int(np.argmin(over[first_over:]))
    assert over.any() and not over[-1]
    assert fix[:first_over].all()
    assert not fix[first_over:first_clear].any()
    reacq = first_clear + int(round(2.0 * 10.0))
    assert not fix[first_clear:reacq].any()          # limits clear, still reacquiring
    assert fix[reacq:].all()
    lost = samples[first_over]
    assert math.isnan(lost.lat) and math.isnan(lost.lon) and math.isnan(lost.height)
    assert all(math.isnan(v) for v in lost.vel_ned)
    assert lost.satellites == 0 and lost.position_covariance_enu == (0.0,) * 9
    assert lost.t_available == pytest.approx(lost.t + cfg.latency)


def test_limit_logic_and_needs_both():
    # 'and': fast but low (or high but slow) keeps the fix; fast and high loses it.
    cfg = dataclasses.replace(GnssConfig(), limit_logic='and', reacquisition_time=0.0)
    samples = measure_all(cfg, trajectory([600.0, 100.0, 600.0, 100.0],
                                          [2000.0, 20000.0, 20000.0, 2000.0]))
    assert [s.fix for s in samples] == [True, True, False, True]
    cfg = dataclasses.replace(cfg, limit_logic='or')
    samples = measure_all(cfg, trajectory([600.0, 100.0, 600.0, 100.0],
                                          [2000.0, 20000.0, 20000.0, 2000.0]))
    assert [s.fix for s in samples] == [False, False, False, True]


def test_correlated_position_error():
    # Gauss-Markov position error, tau = 30 s, at 10 Hz: lag-1 autocorrelation
    # exp(-0.1/30) = 0.9967; 20000 epochs = 67 tau: standard error of phi ~ sqrt((1 - phi^2) /
    # N) = 5.8e-4; tolerance 0.004 (white would give ~0).
    cfg = dataclasses.replace(GnssConfig(), position_correlation_time=30.0)
    samples = measure_all(cfg, [pad_truth(t=k / 10.0) for k in range(20000)])
    north = np.array([ned_of(s)[0] for s in samples])
    x = north - north.mean()
    phi = np.dot(x[:-1], x[1:]) / np.dot(x, x)
    assert phi == pytest.approx(math.exp(-0.1 / 30.0), abs=0.004)


def test_default_position_error_is_correlated_over_minutes():
    # The default receiver: Gauss-Markov position error, tau = 300 s (real receivers' errors
    # are correlated over minutes; white metres of noise fail PX4's on-ground drift checks).
    cfg = GnssConfig()
    assert cfg.position_correlation_time == 300.0
    # Stationary from the first epoch: the first fix of 600 independent receivers (seeds)
    # has sigma 1.5 / 1.5 / 3 m (relative standard error 1/sqrt(1200) = 2.9 %; within 12 %)
    # and zero mean (standard error 0.06 / 0.12 m; within 0.3 / 0.6 m).
    first = np.array([ned_of(measure_all(cfg, [pad_truth()], seed=k)[0]) for k in range(600)])
    assert np.std(first, axis=0) == pytest.approx([1.5, 1.5, 3.0], rel=0.12)
    assert np.abs(first.mean(axis=0)) == pytest.approx([0.0, 0.0, 0.0], abs=0.6)
    assert np.abs(first[:, :2].mean(axis=0)).max() < 0.3
    # Drift: the change over dt has sigma s sqrt(2 (1 - exp(-dt / tau))): over 1 s 0.122 m
    # horizontally, 0.245 m vertically (white: 2.1 / 4.2 m). 3000 s of one receiver, 3000
    # one-second differences (increments of a GM process over disjoint spans are nearly
    # independent: relative standard error ~1.3 %; within 10 %).
    samples = measure_all(cfg, [pad_truth(t=k / 10.0) for k in range(30001)], seed=3)
    ned = np.array([ned_of(s) for s in samples[::10]])
    step = np.diff(ned, axis=0)
    k = math.sqrt(2.0 * (1.0 - math.exp(-1.0 / 300.0)))
    assert np.std(step, axis=0) == pytest.approx([1.5 * k, 1.5 * k, 3.0 * k], rel=0.10)
    # PX4's pre-flight drift check (EKF2_REQ_HDRIFT 0.1 m/s, EKF2_REQ_VDRIFT 0.2 m/s on a
    # filtered rate): the 10 s drift rate stays well under them
    rate = np.abs(ned[10:] - ned[:-10]) / 10.0
    assert np.percentile(rate[:, :2], 99) < 0.1 and np.percentile(rate[:, 2], 99) < 0.2
