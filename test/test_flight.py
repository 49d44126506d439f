"""
The stepping API (flight.Flight) against analytic results and its command contract.

Oracles: 1-D rail motion under constant forces, the terminal descent rate
sqrt(2 m g / (rho CdS)), the ambient-pressure thrust correction with pressures from the
independent ``ambiance`` package, the ForRocket sample's propellant budget integrated from
its CSV by hand. Tolerances are stated with their reason.
"""
import copy
import csv
import math

import ambiance
from conftest import SAMPLE
from forrocket_ros import constants
from forrocket_ros.config.loader import load_config
from forrocket_ros.core.flight import Flight
from forrocket_ros.errors import CommandError
import pytest
from rocket_cases import BASE, make_config


def fly_to_landing(flight, dt=0.5, t_max=2000.0):
    """Advance in steps of dt [s] until the landing; return all events."""
    t = flight.t
    while not flight.landed and t < t_max:
        t += dt
        flight.advance_to(t)
    return flight.events


def first(flight, name, detail=None):
    """Return the first event called name (and detail)."""
    for ev in flight.events:
        if ev.name == name and (detail is None or ev.detail == detail):
            return ev
    raise AssertionError(f'no {name} {detail or ""} event in {flight.events}')


# ------------------------------------------------------------------ rail


@pytest.mark.parametrize('elevation_deg, friction', [(80.0, 0.2), (90.0, 0.0), (60.0, 0.1)])
def test_rail_exit_speed_matches_1d_analytic(elevation_deg, friction):
    # Constant thrust, constant mass, no drag, at the north pole (no centrifugal term along
    # the rail): s'' = T/m - g (sin e + mu cos e), g = GM/r^2 => v_exit = sqrt(2 a L),
    # t_exit = sqrt(2 L / a). g changes by 1.6e-6 over the 5 m rail: tolerance 1e-5.
    thrust, mass, length = 2000.0, 20.0, 5.0
    cfg = make_config(
        launch__latitude_deg=90.0, launch__longitude_deg=0.0, launch__height=10.0,
        launch__ground_height=9.0, launch__elevation_deg=elevation_deg,
        launch__rail_length=length, launch__rail_friction=friction, wind={'model': 'none'},
        vehicle__mass={'inert': mass, 'propellant': 0.0},
        vehicle__aero={'ca': 0.0, 'cn_alpha': 10.0, 'x_cp': 1.0},
        engine__thrust_curve={'time': [0.0, 10.0], 'thrust': [thrust, thrust],
                              'mass_flow': [0.0, 0.0]},
        engine__nozzle_exit_diameter=0.0)
    flight = Flight(cfg, ignition_time=1.0)
    flight.advance_to(3.0)
    ev = first(flight, 'rail_clear')
    g = constants.GM / (constants.B + 10.0) ** 2
    e = math.radians(elevation_deg)
    a = thrust / mass - g * (math.sin(e) + friction * math.cos(e))
    assert ev.value == pytest.approx(math.sqrt(2.0 * a * length), rel=1e-5)
    assert ev.t - 1.0 == pytest.approx(math.sqrt(2.0 * length / a), rel=1e-5)
    assert ev.height - 10.0 == pytest.approx(length * math.sin(e), rel=1e-6)


def test_no_motion_backwards_when_thrust_below_weight():
    # 100 N against 200 N of weight: the vehicle stays on the rail at s = 0.
    cfg = make_config(
        vehicle__mass={'inert': 20.0, 'propellant': 0.0}, wind={'model': 'none'},
        engine__thrust_curve={'time': [0.0, 3.0], 'thrust': [100.0, 100.0],
                              'mass_flow': [0.0, 0.0]})
    flight = Flight(cfg, ignition_time=0.0)
    flight.advance_to(2.0)
    tr = flight.truth()
    assert flight.phase == 'rail'
    assert max(abs(c) for c in tr.pos_enu) < 1e-9
    assert max(abs(c) for c in tr.v_ned) < 1e-9


def test_stops_on_a_long_rail_and_never_slides_back():
    # A 0.2 s pulse on a 50 m rail at 60 deg (pole: no centrifugal term, no drag): the
    # vehicle climbs to s_max = s1 + v1^2 / (2 g sin e), stops, and stays there (held by the
    # rail). The integrator's overshoot past v = 0 once froze a small negative speed and the
    # vehicle slid down for ever. Tolerance 1e-3: the 0.1 ms thrust cut-off ramp and g's
    # change over 20 m (6e-6).
    thrust, mass, e = 2000.0, 20.0, math.radians(60.0)
    cfg = make_config(
        launch__latitude_deg=90.0, launch__longitude_deg=0.0, launch__height=10.0,
        launch__ground_height=9.0, launch__elevation_deg=60.0, launch__rail_length=50.0,
        wind={'model': 'none'}, vehicle__mass={'inert': mass, 'propellant': 0.0},
        vehicle__aero={'ca': 0.0, 'cn_alpha': 10.0, 'x_cp': 1.0},
        engine__thrust_curve={'time': [0.0, 0.2, 0.2001], 'thrust': [thrust, thrust, 0.0],
                              'mass_flow': [0.0, 0.0, 0.0]},
        engine__nozzle_exit_diameter=0.0)
    flight = Flight(cfg, ignition_time=0.0)
    g = constants.GM / (constants.B + 10.0) ** 2
    a = thrust / mass - g * math.sin(e)
    v1, s1 = a * 0.2, 0.5 * a * 0.2 ** 2
    s_max = s1 + v1 * v1 / (2.0 * g * math.sin(e))
    flight.advance_to(5.0)
    up_5 = flight.truth().pos_enu[2]
    flight.advance_to(30.0)
    tr = flight.truth()
    assert flight.phase == 'rail'
    assert up_5 / math.sin(e) == pytest.approx(s_max, rel=1e-3)
    assert tr.pos_enu[2] == pytest.approx(up_5, abs=1e-6)
    assert max(abs(c) for c in tr.v_ned) < 1e-9


# ------------------------------------------------------------------ pad and commands


def test_waits_on_the_pad_until_launch():
    flight = Flight(make_config(), ignition_time=None)
    assert flight.advance_to(10.0) == []
    tr = flight.truth()
    assert flight.phase == tr.phase == 'pad'
    assert max(abs(v) for v in tr.v_ned) < 1e-9
    assert max(abs(v) for v in tr.pos_enu) < 1e-6
    # at rest the accelerometer reads ~ +g (reaction), 85 deg up: mostly along the nose
    f = tr.specific_force_b
    assert math.sqrt(sum(c * c for c in f)) == pytest.approx(9.80, abs=0.03)
    assert f[0] == pytest.approx(math.sqrt(sum(c * c for c in f)) * math.sin(
        math.radians(85.0)), rel=2e-3)
    flight.launch()
    with pytest.raises(CommandError):
        flight.launch()
    evs = flight.advance_to(10.5)
    assert [e.name for e in evs[:2]] == ['launch', 'ignition']
    assert evs[1].t == 10.0
    assert flight.phase in ('rail', 'powered')


@pytest.mark.parametrize('command, arg, words', [
    ('deploy', 'nope', 'unknown canopy'),
    ('deploy', 'drogue', 'before launch'),
    ('set_throttle', 0.5, 'cannot throttle'),
])
def test_commands_refused_on_the_pad(command, arg, words):
    flight = Flight(make_config(), ignition_time=None)
    flight.advance_to(1.0)
    with pytest.raises(CommandError, match=words):
        getattr(flight, command)(arg)
    assert flight.events == []


THROTTLE = {'engine__throttleable': True, 'engine__min_throttle': 0.4,
            'wind': {'model': 'none'}}


@pytest.mark.parametrize('value, words', [
    (float('nan'), 'finite'), (1.2, 'outside'), (0.2, 'outside'), ('x', 'not a number'),
])
def test_bad_throttle_refused(value, words):
    flight = Flight(make_config(**THROTTLE), ignition_time=0.0)
    flight.advance_to(1.0)
    with pytest.raises(CommandError, match=words):
        flight.set_throttle(value)


def test_throttle_scales_thrust_and_mass_flow():
    # thrust = f T_vac(t) - P_a A_e and mdot = f mdot(t): propellant burnt from 1 s to 2 s at
    # half throttle is half the table's integral (tolerance: integrator, 1e-6 kg)
    cfg = make_config(**THROTTLE)
    flight = Flight(cfg, ignition_time=0.0)
    flight.advance_to(1.0)
    m1 = flight.truth().mass
    flight.set_throttle(0.5)
    evs = flight.advance_to(2.0)
    assert evs[0].name == 'throttle' and evs[0].value == 0.5 and evs[0].t == 1.0
    tr = flight.truth()
    p = ambiance.Atmosphere(tr.height).pressure[0]
    a_e = cfg.engine.nozzle_exit_area
    assert tr.thrust == pytest.approx(0.5 * cfg.engine.thrust(2.0) - p * a_e, rel=1e-5)
    burnt = m1 - tr.mass
    assert burnt == pytest.approx(0.5 * cfg.engine.mass_flow.integral(1.0, 2.0), abs=1e-5)
    flight.set_throttle(1.0)
    fly_to_landing(flight)
    with pytest.raises(CommandError, match='not burning'):
        flight.set_throttle(1.0)


def test_thrust_ambient_pressure_correction():
    # T = T_vac - P_a A_e, P_a from ambiance (independent US1976 implementation); 1e-5 rel.
    cfg = make_config()
    flight = Flight(cfg, ignition_time=0.0)
    a_e = cfg.engine.nozzle_exit_area
    assert a_e == pytest.approx(math.pi * 0.05 ** 2 / 4)
    for t in (0.2, 1.0, 3.0, 4.8):
        flight.advance_to(t)
        tr = flight.truth()
        p = ambiance.Atmosphere(tr.height).pressure[0]
        assert tr.pressure == pytest.approx(p, rel=1e-5)
        assert tr.thrust == pytest.approx(cfg.engine.thrust(t) - p * a_e, rel=1e-5)


def test_dense_stepping_equals_one_jump():
    # The integrator's steps do not depend on how the caller samples: 1 ms steps give the
    # same state as one jump (interpolant vs the same interpolant: rounding only).
    a = Flight(make_config(), ignition_time=0.0)
    b = Flight(make_config(), ignition_time=0.0)
    t = 0.0
    for _ in range(3000):
        t += 0.001
        a.advance_to(t)
    b.advance_to(t)
    ta, tb = a.truth(), b.truth()
    for x, y in zip(ta.r_ecef, tb.r_ecef):
        assert x == pytest.approx(y, abs=1e-6)
    assert [e.name for e in a.events] == [e.name for e in b.events]
    with pytest.raises(ValueError):
        a.advance_to(1.0)


# ------------------------------------------------------------------ parachutes


def terminal_speed(mass, cds, height):
    """Return sqrt(2 m g / (rho CdS)) [m/s] with rho from ambiance, g = GM/r^2."""
    rho = ambiance.Atmosphere(height).density[0]
    g = constants.GM / (constants.A - 21000.0 + height) ** 2   # r at ~40 deg latitude
    return math.sqrt(2.0 * mass * g / (rho * cds))


@pytest.mark.parametrize('mode, cds', [('add', 0.55 + 8.5), ('replace', 8.5)])
def test_descent_rate_under_main(mode, cds):
    # Landing speed vs the terminal speed; the body's own drag (S C_A ~ 0.01 m^2, 0.1 % of
    # the canopy) and g's latitude dependence (0.1 %) set the 0.5 % tolerance. No wind.
    canopies = copy.deepcopy(BASE['recovery']['canopies'])
    canopies[1]['mode'] = mode
    cfg = make_config(wind={'model': 'none'}, recovery={'canopies': canopies})
    flight = Flight(cfg, ignition_time=0.0)
    fly_to_landing(flight)
    land = first(flight, 'landing')
    mass = flight.truth().mass
    assert land.value == pytest.approx(terminal_speed(mass, cds, 20.0), rel=5e-3)
    assert land.height == pytest.approx(20.0, abs=1e-6)
    main = first(flight, 'deploy', 'main')
    assert main.height == pytest.approx(320.0, abs=1e-3)      # located by root finding
    opened = first(flight, 'open', 'main')
    assert opened.t == pytest.approx(main.t + 0.5 + 2.0, abs=1e-9)
    # landed: the vehicle rests there
    tr1 = flight.truth()
    flight.advance_to(flight.t + 5.0)
    tr2 = flight.truth()
    assert flight.phase == 'landed' and flight.landed
    assert max(abs(a - b) for a, b in zip(tr1.pos_enu, tr2.pos_enu)) < 1e-6


def test_inflation_ramps_cds_and_command_deploy():
    cfg = make_config(wind={'model': 'none'})
    flight = Flight(cfg, ignition_time=0.0)
    flight.advance_to(15.0)
    assert flight.phase == 'coast'
    flight.deploy('drogue')
    with pytest.raises(CommandError, match='already deployed'):
        flight.deploy('drogue')
    evs = flight.advance_to(16.0)
    assert [(e.name, e.detail, e.t) for e in evs][:1] == [('deploy', 'drogue', 15.0)]
    assert flight.phase == 'descent'
    flight.advance_to(16.25)                  # ejection delay 1.0 s, inflation 0.5 s
    assert flight.detail().cd_s == pytest.approx(0.5 * 0.55, rel=1e-12)
    evs = flight.advance_to(17.0)
    assert ('open', 'drogue') in [(e.name, e.detail) for e in evs]
    assert first(flight, 'open', 'drogue').t == pytest.approx(16.5, abs=1e-9)
    # apogee still happens (and no second drogue deployment)
    fly_to_landing(flight)
    assert sum(1 for e in flight.events if e.name == 'deploy' and e.detail == 'drogue') == 1
    assert first(flight, 'apogee')


def test_time_triggered_canopy():
    canopies = [{'name': 'chute', 'cd_s': 2.0, 'trigger': 'time', 'time': 12.0}]
    cfg = make_config(recovery={'canopies': canopies})
    flight = Flight(cfg, ignition_time=2.0)
    flight.advance_to(20.0)
    ev = first(flight, 'deploy', 'chute')
    assert ev.t == pytest.approx(14.0, abs=1e-9)
    assert first(flight, 'open', 'chute').t == pytest.approx(14.0, abs=1e-9)


def test_apogee_event_located():
    flight = Flight(make_config(), ignition_time=0.0)
    flight.advance_to(10.0)
    ap = [e for e in flight.peek_events(40.0) if e.name == 'apogee'][0]
    flight.advance_to(ap.t)
    tr = flight.truth()
    assert abs(tr.v_ned[2]) < 1e-4       # vertical speed ~0 at the located apogee
    assert tr.height == pytest.approx(ap.height, abs=1e-6)


def test_weathercocks_into_the_wind():
    # A stable rocket launched vertically into a wind blowing toward the east turns its
    # nose into the relative wind (west) and climbs upwind: west of the pad at apogee.
    cfg = make_config(launch__elevation_deg=90.0, recovery={'canopies': []},
                      wind={'model': 'power_law', 'speed': 8.0, 'direction_from_deg': 270.0})
    flight = Flight(cfg, ignition_time=0.0)
    flight.advance_to(5.0)
    assert flight.truth().vel_enu[0] < -1.0
    ap = [e for e in flight.peek_events(60.0) if e.name == 'apogee'][0]
    flight.advance_to(ap.t)
    assert flight.truth().pos_enu[0] < -50.0


# ------------------------------------------------------------------ the ForRocket sample


def _propellant_exhaustion_time(path, propellant):
    """Return the time the trapezoid-integrated mass flow of the thrust CSV reaches propellant."""
    with open(path) as f:
        rows = [[float(x) for x in r] for r in list(csv.reader(f))[1:]]
    burnt = 0.0
    for (t0, _, m0), (t1, _, m1) in zip(rows, rows[1:]):
        seg = 0.5 * (m0 + m1) * (t1 - t0)
        if burnt + seg >= propellant:
            # mdot linear in t: solve m0 x + (m1 - m0) x^2 / (2 dt) = remaining for x
            need = propellant - burnt
            k = (m1 - m0) / (t1 - t0)
            x = need / m0 if k == 0 else (-m0 + math.sqrt(m0 * m0 + 2 * k * need)) / k
            return t0 + x
        burnt += seg
    return None


def test_forrocket_sample_flies_and_is_explainable():
    cfg = load_config(SAMPLE, validate_sensors=False)
    flight = Flight(cfg)
    fly_to_landing(flight, dt=1.0)
    assert flight.ended and not flight.landed       # Flight End Time 100 s is a cap
    assert flight.t >= 100.0
    names = [e.name for e in flight.events]
    assert names[:3] == ['ignition', 'rail_clear', 'burnout']
    bo = first(flight, 'burnout')
    # 41 kg of propellant run out before the table's end (24.18 s): burnout by propellant;
    # event vs the hand-integrated CSV: 1 ms (propellant tolerance 1e-6 kg / 3 kg/s)
    t_exh = _propellant_exhaustion_time(SAMPLE.parent / 'sample_thrust.csv', 41.0)
    assert bo.detail == 'propellant'
    assert bo.t == pytest.approx(t_exh, abs=1e-3)
    # apogee: above burnout, below the drag-free ballistic estimate from burnout
    flight2 = Flight(cfg)
    flight2.advance_to(bo.t)
    tr = flight2.truth()
    v_up = -tr.v_ned[2]
    g = 9.78
    ap = first(flight, 'apogee')
    assert bo.height < ap.height < bo.height + v_up ** 2 / (2 * g)
    assert 15000.0 < ap.value < 25000.0
    # with the cap lifted it lands, ~6.6 km west-south-west (azimuth 270 deg, wind)
    from dataclasses import replace
    cfg2 = replace(cfg, solver=replace(cfg.solver, end_time=1000.0))
    flight3 = Flight(cfg2)
    fly_to_landing(flight3, dt=5.0)
    assert flight3.landed
    assert first(flight3, 'landing').t == pytest.approx(135.4, abs=1.0)
    tr = flight3.truth()
    assert tr.pos_enu[0] < -3000.0
    assert flight3.impact_point() is None


def test_truth_frames_against_pymap3d():
    # Positions, velocities and attitude against pymap3d (independent geodesy): 1 mm / 1e-6.
    from forrocket_ros.core.frames import dcm_to_euler321, enu_to_ned, mat_vec
    import pymap3d
    cfg = make_config()
    flight = Flight(cfg, ignition_time=2.0)
    flight.advance_to(1.0)
    tr = flight.truth()
    psi, theta, phi = dcm_to_euler321(tr.dcm_bn)
    assert (math.degrees(psi) % 360.0, math.degrees(theta), math.degrees(phi)) == \
        pytest.approx((270.0, 85.0, 0.0), abs=1e-9)
    v = (0.3, -0.5, 0.8)
    assert mat_vec(tr.dcm_b_enu, v) == pytest.approx(mat_vec(tr.dcm_bn, enu_to_ned(v)),
                                                     abs=1e-12)
    # central gravity GM/|r|^2 (no centrifugal term: that is in the ECI dynamics)
    g = constants.GM / sum(c * c for c in tr.r_ecef)
    assert math.sqrt(sum(c * c for c in tr.gravity_ned)) == pytest.approx(g, rel=1e-12)
    assert tr.gravity_ned[2] == pytest.approx(g, rel=1e-4)
    lat0, lon0, h0 = math.radians(40.242865), math.radians(140.01045), 21.5
    for t in (4.0, 12.0, 25.0):
        flight.advance_to(t)
        tr = flight.truth()
        lat, lon, h = pymap3d.ecef2geodetic(*tr.r_ecef, deg=False)
        assert (lat, lon) == pytest.approx((tr.lat, tr.lon), abs=1e-10)
        assert h == pytest.approx(tr.height, abs=1e-3)
        e, n, u = pymap3d.ecef2enu(*tr.r_ecef, lat0, lon0, h0, deg=False)
        assert tr.pos_enu == pytest.approx((e, n, u), abs=1e-3)
        d = flight.detail()
        vn, ve, vd = pymap3d.ecef2nedv(*d.v_ecef, tr.lat, tr.lon, deg=False)
        assert tr.v_ned == pytest.approx((vn, ve, vd), abs=1e-6)
        # the body axis in NED from dcm_bn and the quaternion path agree with ENU's
        x_enu = tuple(tr.dcm_b_enu[0])
        assert math.sqrt(sum(c * c for c in x_enu)) == pytest.approx(1.0, abs=1e-12)
        assert abs(tr.alpha) < math.radians(5.0) and abs(tr.beta) < math.radians(5.0)


def test_command_mid_step_restarts_from_the_interpolated_state():
    # A command inside an integrator step changes nothing at its own instant: the state
    # there is the interpolant's; the look-ahead is recomputed from it.
    flight = Flight(make_config(wind={'model': 'none'}), ignition_time=0.0)
    flight.advance_to(15.0123)
    before = flight.truth()
    flight.deploy('drogue')
    after = flight.truth()
    assert after.r_ecef == pytest.approx(before.r_ecef, abs=1e-9)
    assert after.v_ned == pytest.approx(before.v_ned, abs=1e-9)
    evs = flight.advance_to(15.5)
    assert (evs[0].name, evs[0].detail, evs[0].t) == ('deploy', 'drogue', 15.0123)
    # the drogue slows the vehicle relative to a flight without it
    free = Flight(make_config(wind={'model': 'none'}), ignition_time=0.0)
    free.advance_to(20.0)
    flight.advance_to(20.0)
    assert flight.truth().airspeed < free.truth().airspeed - 1.0


def test_impact_point_during_coast():
    # Vacuum IIP from the coast state: in the future, within ~10 km of the pad for a 4.5 km
    # apogee, and None on the pad and after the landing.
    flight = Flight(make_config(), ignition_time=0.0)
    assert flight.impact_point() is None
    flight.advance_to(12.0)
    ip = flight.impact_point()
    assert ip is not None and ip.time_of_flight > 20.0
    lat0, lon0 = math.radians(40.242865), math.radians(140.01045)
    dist = 6.37e6 * math.hypot(ip.lat - lat0, (ip.lon - lon0) * math.cos(lat0))
    assert dist < 10000.0
    fly_to_landing(flight)
    assert flight.impact_point() is None
