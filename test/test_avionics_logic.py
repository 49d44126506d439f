"""
Barometer-only apogee/main detection on synthetic flights through the real barometer model.

A vertical point-mass flight (thrust, quadratic drag in the 1976 atmosphere, gravity) is
integrated by scipy's solve_ivp with its own apogee event: that is the oracle for the time of
apogee and the height at any time. After apogee the drag area becomes a drogue's. The
simulator's own ``Barometer`` (port lag 0.05 s, 1.2 Pa noise, 1 Pa steps, transonic error
``0.05 q f(M)`` near Mach 1 by default) turns the trajectory into readings at 50 Hz, and the
detector sees only those.

Tolerances: the drogue command must come after the true apogee and within 1.0 s of it (the
confirmation is 8 samples = 0.16 s; filter and port lag and the slow speed change at apogee,
about g, make up the rest); the main within 10 m below ``main_altitude`` (descent ~15-25 m/s:
5 confirming samples = 0.1 s is 2.5 m, plus lag).
"""
import math

from forrocket_ros.avionics.detector import ApogeeDetector, AvionicsConfig
from forrocket_ros.core.atmosphere import us1976
from forrocket_ros.sensors.baro import Barometer
from forrocket_ros.sensors.config import BaroConfig, TransonicConfig
from forrocket_ros.sensors.kinematics import kinematic_truth
import numpy
import pytest
from scipy.integrate import solve_ivp

G = 9.80665
LAT, LON, PAD_H = math.radians(40.0), math.radians(140.0), 40.0


def vertical_flight(m0, m_prop, thrust, t_burn, cd_a, cd_a_drogue):
    """Return (height(t) [m above the pad], speed(t) [m/s], t_apogee [s], t_land [s])."""
    def rhs(t, y, cd):
        h, v = y
        m = m0 - m_prop * min(t, t_burn) / t_burn
        f = thrust if t < t_burn else 0.0
        drag = 0.5 * us1976(PAD_H + h).density * v * abs(v) * cd
        return [v, (f - drag) / m - G]

    def apogee(t, y, cd):
        return y[1]
    apogee.terminal, apogee.direction = True, -1

    def ground(t, y, cd):
        return y[0]
    ground.terminal, ground.direction = True, -1
    up = solve_ivp(rhs, (0.0, 300.0), [0.0, 0.0], args=(cd_a,), events=apogee,
                   dense_output=True, max_step=0.01, rtol=1e-10, atol=1e-9)
    t_apogee = float(up.t_events[0][0])
    down = solve_ivp(rhs, (t_apogee, t_apogee + 3000.0), up.y[:, -1], args=(cd_a_drogue,),
                     events=ground, dense_output=True, max_step=0.05, rtol=1e-10, atol=1e-9)

    def state(t):
        y = up.sol(t) if t <= t_apogee else down.sol(t)
        return float(y[0]), float(y[1])
    return state, t_apogee, float(down.t[-1])


def fly(state, t_end, baro_config, detector, seed=1, pad_time=3.0, stop_at_main=True):
    """Feed the detector 50 Hz barometer readings; return [(t, canopy)] and the max Mach."""
    baro = Barometer(baro_config, numpy.random.default_rng(seed), t0=0.0)
    commands = []
    max_mach = 0.0
    k = 0
    while True:
        t = k / baro_config.rate
        k += 1
        if t > t_end + pad_time:
            break
        h, v = state(max(0.0, t - pad_time))
        truth = kinematic_truth(t, LAT, LON, PAD_H + h, v_ned=(0.0, 0.0, -v))
        max_mach = max(max_mach, truth.mach)
        s = baro.sample(truth)
        for name in detector.update(t, s.pressure, s.pressure_variance):
            commands.append((t - pad_time, name))
        if stop_at_main and len(commands) >= 2:
            break
    return commands, max_mach


FLIGHTS = {  # name: (m0 [kg], propellant [kg], thrust [N], burn [s], CdA [m^2], drogue CdA)
    'subsonic_700m': (6.0, 1.0, 400.0, 2.0, 0.004, 0.3),
    'transonic_3km': (6.0, 1.5, 1200.0, 2.0, 0.0032, 0.3),
    'supersonic_3.6km': (6.0, 1.5, 1500.0, 2.0, 0.0032, 0.3),
}


@pytest.mark.parametrize('name', FLIGHTS)
@pytest.mark.parametrize('gain', [0.0, 0.05, 0.1])
def test_drogue_at_apogee_and_main_at_altitude(name, gain):
    state, t_apogee, t_land = vertical_flight(*FLIGHTS[name])
    config = BaroConfig(transonic=TransonicConfig(gain=gain))
    det = ApogeeDetector(AvionicsConfig(main_altitude=150.0))
    commands, max_mach = fly(state, t_land, config, det)
    assert [c for _, c in commands] == ['drogue', 'main'], commands
    t_drogue, t_main = commands[0][0], commands[1][0]
    assert t_apogee <= t_drogue <= t_apogee + 1.0, (t_drogue, t_apogee)
    h_main, v_main = state(t_main)
    assert 140.0 <= h_main <= 150.0, h_main
    assert v_main < 0.0
    assert det.apogee_height == pytest.approx(state(t_apogee)[0], abs=15.0)
    if name != 'subsonic_700m':
        assert max_mach > 1.1       # the flight really went through the transonic window


@pytest.mark.parametrize('name', ['transonic_3km', 'supersonic_3.6km'])
def test_transonic_dip_fools_a_detector_without_lockout(name):
    # The same readings with the lockouts disabled fire far before apogee: the lockout is
    # what makes the detector above robust, not a lucky filter setting.
    state, t_apogee, t_land = vertical_flight(*FLIGHTS[name])
    naive = ApogeeDetector(AvionicsConfig(lockout_time=0.0, lockout_hold=0.0))
    commands, _ = fly(state, t_land, BaroConfig(), naive)
    assert commands and commands[0][1] == 'drogue'
    assert commands[0][0] < t_apogee - 5.0, (commands, t_apogee)


def test_pad_noise_never_launches():
    det = ApogeeDetector()
    commands, _ = fly(lambda t: (0.0, 0.0), 120.0, BaroConfig(noise=5.0), det, pad_time=0.0)
    assert commands == [] and det.state == 'pad'
    assert abs(det.height) < 2.0


def test_bad_readings_are_ignored():
    det = ApogeeDetector()
    for t, p in [(0.0, 101000.0), (0.02, math.nan), (0.04, -5.0), (0.0, 101000.0),
                 (0.06, math.inf)]:
        assert det.update(t, p) == []
    assert det.rejected == 4 and det.state == 'pad'


@pytest.mark.parametrize('field, value', [('main_altitude', -1.0), ('main_altitude', math.nan),
                                          ('descending_samples', 0), ('lockout_speed', 0.0),
                                          ('drogue_canopy', 3)])
def test_config_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        AvionicsConfig(**{field: value})


def test_reset_rearms():
    state, t_apogee, t_land = vertical_flight(*FLIGHTS['subsonic_700m'])
    det = ApogeeDetector()
    fly(state, t_land, BaroConfig(), det)
    assert det.state == 'main'
    det.reset()
    commands, _ = fly(state, t_land, BaroConfig(), det, seed=2)
    assert [c for _, c in commands] == ['drogue', 'main']
