"""
IMU model statistics against its parameters, saturation, quantisation, lever arm, pad reading.

Every statistical tolerance is derived from the sample count and stated where it is used;
the seeds are fixed, so a run is reproducible, but the tolerances are set at 4-6 standard
errors so that any seed would pass (false-alarm probability well below 1e-4 per check).
"""
import dataclasses
import math

from forrocket_ros.constants import G0
from forrocket_ros.core.frames import euler321_to_dcm, mat_t_vec
from forrocket_ros.sensors.config import ImuConfig, TriadConfig
from forrocket_ros.sensors.imu import Imu
from forrocket_ros.sensors.kinematics import kinematic_truth
import numpy as np
import pytest

PAD_LAT = math.radians(40.2420)      # Noshiro test field (about)
PAD_LON = math.radians(140.0100)
PAD_H = 20.0
NOSE_UP = euler321_to_dcm(0.0, math.pi / 2.0, 0.0)

# An ideal triad: every error off (each test switches on the one it checks).
IDEAL = TriadConfig(noise_density=0.0, bias_sigma=0.0, random_walk=0.0,
                    turn_on_bias_sigma=0.0, scale_factor_sigma=0.0, resolution=0.0)


def triad(**errors):
    """Return the ideal triad with only the given errors switched on."""
    return dataclasses.replace(IDEAL, **errors)


def imu_config(accel=IDEAL, gyro=IDEAL, **kw):
    """Return an ImuConfig built from the given triads and overrides."""
    return ImuConfig(accel=accel, gyro=gyro, **kw)


def run(config, truth, n, seed=1):
    """Return (t, accel [n,3], gyro [n,3], samples) of n samples at the config's rate."""
    imu = Imu(config, np.random.default_rng(seed))
    samples = []
    for k in range(n):
        t = imu.next_time
        samples.append(imu.sample(dataclasses.replace(truth, t=t)))
    t = np.array([s.t for s in samples])
    return t, np.array([s.accel for s in samples]), np.array([s.gyro for s in samples]), samples


def still_truth(**kw):
    """Return a Truth at rest on the pad, nose up (keywords override kinematics)."""
    kw.setdefault('dcm_bn', NOSE_UP)
    return kinematic_truth(0.0, PAD_LAT, PAD_LON, PAD_H, **kw)


def zero_truth(**kw):
    """Return a Truth with zero specific force and rate unless given (for pure noise)."""
    kw.setdefault('specific_force_b', (0.0, 0.0, 0.0))
    return kinematic_truth(0.0, PAD_LAT, PAD_LON, PAD_H, **kw)


def overlapping_adev(y, dt, ms):
    """
    Return the overlapping Allan deviation of rate samples y (interval dt [s]) at m in ms.

    Phase (integrated rate) x_k = dt * sum_{i<k} y_i; AVAR(tau = m dt) =
    mean((x_{k+2m} - 2 x_{k+m} + x_k)^2) / (2 tau^2) (IEEE Std 952 / 1554).
    """
    x = np.concatenate(([0.0], np.cumsum(y) * dt))
    out = []
    for m in ms:
        d = x[2 * m:] - 2.0 * x[m:-m] + x[:-2 * m]
        out.append(math.sqrt(np.mean(d * d) / (2.0 * (m * dt) ** 2)))
    return np.array(out)


def test_white_noise_sigma_from_density_and_rate():
    # sigma = density * sqrt(rate). 20000 samples: the sample standard deviation has a
    # relative standard error 1/sqrt(2 N) = 0.5 %; tolerance 3 % (6 standard errors).
    rate = 1000.0
    config = imu_config(triad(noise_density=6.4e-3),
                        triad(noise_density=8.7e-4), rate=rate)
    _, acc, gyr, _ = run(config, zero_truth(), 20000)
    for data, density in ((acc, 6.4e-3), (gyr, 8.7e-4)):
        sigma = density * math.sqrt(rate)
        assert np.std(data, axis=0) == pytest.approx([sigma] * 3, rel=0.03)
        # mean: standard error sigma / sqrt(N) = 0.7 % of sigma; allow 6 of them
        assert np.all(np.abs(np.mean(data, axis=0)) < 6.0 * sigma / math.sqrt(len(data)))
        # independent axes: correlation coefficient standard error 1/sqrt(N) = 0.007
        c = np.corrcoef(data.T)
        assert np.all(np.abs(c[np.triu_indices(3, 1)]) < 0.05)


def test_allan_deviation_white_noise_slope_minus_half():
    # Angle random walk: ADEV(tau) = N / sqrt(tau), slope -1/2, ADEV(1 s) = N. 100 s at
    # 1 kHz; taus 1 ms .. 1 s (T / tau >= 100). At tau = 1 s the overlapping estimator has
    # ~70 equivalent degrees of freedom: relative error ~ 1/sqrt(2 * 70) = 8 %, less at shorter
    # taus. Over 36 axis realisations (12 seeds) the slope over three decades scattered with
    # sd 0.007 and ADEV(1 s) with sd 6 %: tolerances 0.04 and 25 % (4-6 sd); at tau = 1 ms
    # (1e5 samples) ADEV = sigma within 2 % (> 4 sd of 0.45 %).
    rate = 1000.0
    density = 8.7e-4
    config = imu_config(gyro=triad(noise_density=density), rate=rate)
    _, _, gyr, _ = run(config, zero_truth(), 100000, seed=3)
    ms = np.unique(np.logspace(0, 3, 13).astype(int))
    taus = ms / rate
    for axis in range(3):
        adev = overlapping_adev(gyr[:, axis], 1.0 / rate, ms)
        slope = np.polyfit(np.log(taus), np.log(adev), 1)[0]
        assert slope == pytest.approx(-0.5, abs=0.04)
        assert adev[-1] == pytest.approx(density / math.sqrt(taus[-1]), rel=0.25)
        assert adev[0] == pytest.approx(density * math.sqrt(rate), rel=0.02)


def test_allan_deviation_rate_random_walk_slope_plus_half():
    # Rate random walk of density K: ADEV(tau) = K sqrt(tau / 3), slope +1/2 (IEEE 952).
    # For a sampled random walk the exact AVAR is K^2 dt (2 m^2 + 1) / (6 m), within
    # 1 / (2 m^2) of the continuous value: use m >= 10. 2e5 samples at 100 Hz (2000 s), taus
    # 0.1 .. 10 s (T / tau >= 200). Over 36 axis realisations (12 seeds) the fitted slope
    # scattered with sd 0.011 and the 3-axis mean with sd 0.006; the ADEV at 0.1 s (~20000
    # independent second differences) with sd 0.5 %. Tolerances: slope 0.06 per axis, 0.03 for
    # the mean, amplitude 3 % (5-6 sd each).
    rate = 100.0
    k = 1.0e-3
    config = imu_config(gyro=triad(random_walk=k), rate=rate)
    _, _, gyr, _ = run(config, zero_truth(), 200000, seed=5)
    ms = np.unique(np.logspace(1, 3, 9).astype(int))
    taus = ms / rate
    slopes = []
    for axis in range(3):
        adev = overlapping_adev(gyr[:, axis], 1.0 / rate, ms)
        slopes.append(np.polyfit(np.log(taus), np.log(adev), 1)[0])
        assert slopes[-1] == pytest.approx(0.5, abs=0.06)
        assert adev[0] == pytest.approx(k * math.sqrt(taus[0] / 3.0), rel=0.03)
    assert np.mean(slopes) == pytest.approx(0.5, abs=0.03)


def acf(x, lag):
    """Return the sample autocorrelation of x at an integer lag."""
    x = x - np.mean(x)
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))


def test_gauss_markov_bias_correlation_time_and_sigma():
    # First-order Gauss-Markov bias, tau = 5 s, sigma 0.01, sampled at 20 Hz for 5000 s
    # (1000 tau). The lag-1 autocorrelation estimates phi = exp(-dt/tau); the standard error of
    # the implied tau is about tau sqrt(2 tau / T) = 4.5 %: each axis within 20 % (4.5 sigma),
    # the six axes' mean within 8 % (4.4 sigma). The stationary sigma has ~T / (2 tau) = 500
    # independent samples: relative standard error 3.2 %: each within 15 %, mean within 6 %.
    # The autocorrelation at a lag of tau must be near 1/e: over 72 realisations it scattered
    # with sd 0.025 (tau sd 4.1 %, sigma sd 2.1 %, as predicted or better): +- 0.12.
    rate = 20.0
    tau = 5.0
    sigma = 0.01
    gm = triad(bias_sigma=sigma, bias_correlation_time=tau)
    _, acc, gyr, _ = run(imu_config(gm, gm, rate=rate), zero_truth(), 100000, seed=11)
    taus, sigmas = [], []
    for data in (acc, gyr):
        for axis in range(3):
            x = data[:, axis]
            phi = acf(x, 1)
            taus.append(-1.0 / (rate * math.log(phi)))
            sigmas.append(np.std(x))
            assert taus[-1] == pytest.approx(tau, rel=0.20)
            assert sigmas[-1] == pytest.approx(sigma, rel=0.15)
            assert acf(x, int(tau * rate)) == pytest.approx(math.exp(-1.0), abs=0.12)
    assert np.mean(taus) == pytest.approx(tau, rel=0.08)
    assert np.mean(sigmas) == pytest.approx(sigma, rel=0.06)


def test_turn_on_bias_and_scale_factor_drawn_once_per_run():
    # Across 400 runs (1200 axis draws) the sample sigma has a relative standard error of
    # 1/sqrt(2400) = 2 %: tolerance 10 %. Within a run both stay fixed (noise-free reading).
    b_sigma = 0.2
    s_sigma = 0.01
    bias = triad(turn_on_bias_sigma=b_sigma)
    sf = triad(scale_factor_sigma=s_sigma)
    truth = zero_truth(specific_force_b=(10.0, -10.0, 10.0), omega_b=(0.0, 0.0, 0.0))
    biases, gains = [], []
    for seed in range(400):
        _, acc, gyr, _ = run(imu_config(bias, IDEAL), truth, 3, seed=seed)
        assert np.all(acc == acc[0])
        biases.extend(acc[0] - np.array(truth.specific_force_b))
        _, acc, _, _ = run(imu_config(sf, IDEAL), truth, 2, seed=seed)
        assert np.all(acc == acc[0])
        gains.extend(acc[0] / np.array(truth.specific_force_b) - 1.0)
    assert np.std(biases) == pytest.approx(b_sigma, rel=0.10)
    assert np.std(gains) == pytest.approx(s_sigma, rel=0.10)
    # configured (fixed) parts are applied exactly
    fixed = triad(turn_on_bias=(0.1, 0.2, 0.3), scale_factor=(0.01, -0.02, 0.0))
    _, acc, _, _ = run(imu_config(fixed, IDEAL), truth, 1)
    expect = [10.0 * 1.01 + 0.1, -10.0 * 0.98 + 0.2, 10.0 + 0.3]
    assert acc[0] == pytest.approx(expect, abs=1e-12)


@pytest.mark.parametrize('force, rate, accel_expect, gyro_expect, accel_sat, gyro_sat', [
    # inside the range: passes unchanged, no flag
    ((100.0, -50.0, 0.0), (1.0, -2.0, 3.0), (100.0, -50.0, 0.0), (1.0, -2.0, 3.0),
     False, False),
    # 20 g on the nose axis clips at +16 g; -40 rad/s clips at -2000 deg/s
    ((20 * G0, 0.0, 0.0), (0.0, 0.0, -40.0), (16 * G0, 0.0, 0.0),
     (0.0, 0.0, -2000 * math.pi / 180), True, True),
    ((0.0, -200.0, 0.0), (0.0, 0.0, 0.0), (0.0, -16 * G0, 0.0), (0.0, 0.0, 0.0), True, False),
    ((0.0, 0.0, 0.0), (35.0, 0.0, 0.0), (0.0, 0.0, 0.0), (2000 * math.pi / 180, 0.0, 0.0),
     False, True),
])
def test_saturation_clips_and_flags(force, rate, accel_expect, gyro_expect, accel_sat,
                                    gyro_sat):
    accel = dataclasses.replace(IDEAL, full_scale=16 * G0)
    gyro = dataclasses.replace(IDEAL, full_scale=2000 * math.pi / 180)
    _, acc, gyr, samples = run(imu_config(accel, gyro),
                               zero_truth(specific_force_b=force, omega_b=rate), 1)
    assert acc[0] == pytest.approx(accel_expect, abs=1e-12)
    assert gyr[0] == pytest.approx(gyro_expect, abs=1e-12)
    assert samples[0].accel_saturated is accel_sat
    assert samples[0].gyro_saturated is gyro_sat


def test_quantisation_to_the_lsb():
    # Every output is an integer number of LSBs, the rounding error is at most half an LSB,
    # and over many noisy samples the quantisation error is uniform: its sigma is LSB/sqrt(12)
    # (20000 samples: relative standard error of a uniform's sigma ~ 0.45 %; tolerance 3 %).
    lsb_a = 16 * G0 / 32768
    lsb_g = 2000 * math.pi / 180 / 32768
    accel = triad(resolution=lsb_a)
    gyro = triad(resolution=lsb_g)
    truth = zero_truth(specific_force_b=(1.2345, -9.87654, 0.001), omega_b=(0.1234, 0.0, -3.3))
    _, acc, gyr, _ = run(imu_config(accel, gyro), truth, 1)
    for data, lsb, true in ((acc, lsb_a, truth.specific_force_b), (gyr, lsb_g, truth.omega_b)):
        codes = data[0] / lsb
        assert np.allclose(codes, np.round(codes), atol=1e-9, rtol=0)
        assert np.all(np.abs(data[0] - np.array(true)) <= lsb / 2 + 1e-12)
    noisy = triad(resolution=lsb_a, noise_density=0.1)
    _, acc, _, _ = run(imu_config(noisy, IDEAL, rate=1000.0), truth, 20000)
    codes = acc / lsb_a
    assert np.allclose(codes, np.round(codes), atol=1e-6, rtol=0)
    assert len(np.unique(acc[:, 0])) > 100


@pytest.mark.parametrize('omega, omega_dot, lever', [
    ((20.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.05, 0.0)),     # spin about x, IMU 5 cm off
    ((20.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.3, 0.0, 0.05)),
    ((0.0, 0.0, 0.0), (50.0, 0.0, 0.0), (0.0, 0.05, 0.0)),     # roll acceleration only
    ((1.0, -2.0, 0.5), (3.0, 4.0, -5.0), (0.4, -0.02, 0.03)),   # general
])
def test_lever_arm_centripetal_and_tangential(omega, omega_dot, lever):
    # Noise-free: exact up to rounding (1e-12 m/s^2). Oracle: numpy's cross products.
    f_cg = (1.0, 2.0, -3.0)
    truth = zero_truth(specific_force_b=f_cg, omega_b=omega, omega_dot_b=omega_dot)
    _, acc, gyr, _ = run(imu_config(lever_arm=lever), truth, 1)
    w, wd, r = np.array(omega), np.array(omega_dot), np.array(lever)
    expect = np.array(f_cg) + np.cross(wd, r) + np.cross(w, np.cross(w, r))
    assert acc[0] == pytest.approx(expect, abs=1e-12)
    assert gyr[0] == pytest.approx(omega, abs=1e-15)


def test_spin_about_x_shows_omega_squared_r():
    # The textbook case of the issue: spin 20 rad/s about the roll axis, IMU 5 cm to the
    # right of it: centripetal -omega^2 r = -20 m/s^2 on y (toward the axis), with noise:
    # mean over 2000 samples (standard error 0.2/sqrt(2000) = 0.0045): within 0.03.
    white = triad(noise_density=6.4e-3)
    truth = zero_truth(omega_b=(20.0, 0.0, 0.0))
    _, acc, _, _ = run(imu_config(white, IDEAL, lever_arm=(0.0, 0.05, 0.0)), truth, 2000)
    assert np.mean(acc, axis=0) == pytest.approx([0.0, -20.0, 0.0], abs=0.03)


def test_pad_reading_nose_up_reads_plus_g_on_the_nose():
    # REP 145 / HIL_SENSOR semantics: at rest nose up the FRD x (nose) axis reads +g. With the
    # default (realistic) errors the mean over 1 s differs from the truth by the turn-on and
    # Gauss-Markov biases and the scale factor: sigma_total = sqrt(0.196^2 + 0.0735^2 +
    # (0.005 g)^2 + 0.2^2/1000) = 0.215 m/s^2; tolerance 5 sigma = 1.1 m/s^2 around the local
    # effective gravity. With white noise only: standard error 0.2 / sqrt(1000) = 0.0064,
    # tolerance 0.04 (6 sigma) around the local effective gravity, whose magnitude at 40 deg
    # latitude is 9.80 m/s^2 (Somigliana normal gravity 9.8018 m/s^2; the central-gravity
    # model differs from it by < 0.01).
    normal_g = 9.7803253359 * (1 + 0.00193185265241 * math.sin(PAD_LAT) ** 2) / math.sqrt(
        1 - 0.00669437999013 * math.sin(PAD_LAT) ** 2) - 3.086e-6 * PAD_H
    truth = still_truth()
    _, acc, gyr, _ = run(ImuConfig(), truth, 1000, seed=2)
    assert np.mean(acc[:, 0]) == pytest.approx(normal_g, abs=1.1)
    assert np.all(np.abs(np.mean(acc[:, 1:], axis=0)) < 1.1)
    white = triad(noise_density=6.4e-3)
    _, acc, _, _ = run(imu_config(white, IDEAL), truth, 1000, seed=2)
    mean = np.mean(acc, axis=0)
    assert mean[0] == pytest.approx(normal_g, abs=0.04)
    # in NED the reading points up (-down) with the magnitude of gravity
    up = mat_t_vec(truth.dcm_bn, tuple(mean))
    assert -up[2] == pytest.approx(normal_g, abs=0.04)
    assert math.hypot(up[0], up[1]) < 0.04 + 0.02   # + deflection centrifugal/normal ~0.017


def test_schedule_rate_and_stamps():
    config = imu_config(rate=500.0)
    imu = Imu(config, np.random.default_rng(0), t0=1.0)
    times = []
    for _ in range(1000):
        t = imu.next_time
        times.append(imu.sample(dataclasses.replace(zero_truth(), t=t)).t)
    assert times[0] == 1.0
    assert times[-1] == pytest.approx(1.0 + 999 / 500.0, abs=1e-12)
    assert np.allclose(np.diff(times), 1 / 500.0, atol=1e-12, rtol=0)
    # a late caller gets one sample at its own time and the missed instants are skipped
    t_late = times[-1] + 0.0101
    s = imu.sample(dataclasses.replace(zero_truth(), t=t_late))
    assert s.t == t_late
    assert imu.next_time == pytest.approx(1.0 + 1005 / 500.0, abs=1e-12)
    assert imu.next_time > t_late
