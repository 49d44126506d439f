"""
Multi-stage vehicles (core.staging.StagedFlight) against independent oracles.

The vehicle is test/data/forrocket-two-stage (ForRocket files written for these tests; its
README gives the figures). Oracles: the stack's own state at the separation instant (the
upper stage must start from it exactly), mass bookkeeping, momentum, the closed-form
terminal speed sqrt(2 m g / (rho CdS)) with rho from ``ambiance``, the rocket equation
and the vacuum energy equation for a vertical, drag-free flight at the pole.
"""
import dataclasses
import json
import math
from pathlib import Path
import shutil

import ambiance
from forrocket_ros import constants
from forrocket_ros.config.loader import load_config
from forrocket_ros.core.flight import Flight
from forrocket_ros.core.staging import StagedFlight
from forrocket_ros.errors import CommandError, ConfigError
import pytest

DATA = Path(__file__).resolve().parent / 'data' / 'forrocket-two-stage'
SOLVER = DATA / 'two_stage_config_solver.json'


def fly(staged, t_max=1500.0, dt=2.0):
    """Advance until every body has landed; return all (body, Event) pairs."""
    out = []
    t = staged.t
    while not staged.ended and t < t_max:
        t += dt
        out.extend(staged.advance_to(t))
    return out


def first(pairs, body, name, detail=None):
    for b, e in pairs:
        if b == body and e.name == name and (detail is None or e.detail == detail):
            return e
    raise AssertionError(f'no {body} {name} in {pairs}')


def edited_copy(tmp_path, edits):
    """Copy the two-stage files; edits: {file: {dotted|key: value}}; return the solver path."""
    d = tmp_path / 'two'
    shutil.copytree(DATA, d)
    for name, changes in edits.items():
        p = d / name
        data = json.loads(p.read_text())
        for dotted, value in changes.items():
            node = data
            keys = dotted.split('|')
            for k in keys[:-1]:
                node = node[k]
            node[keys[-1]] = value
        p.write_text(json.dumps(data))
    return d / SOLVER.name


@pytest.fixture(scope='module')
def flown():
    """Fly the two-stage vehicle to both landings; return (StagedFlight, events)."""
    staged = StagedFlight(load_config(SOLVER))
    return staged, fly(staged)


def test_files_read_as_stages():
    cfg = load_config(SOLVER)
    s1, s2 = cfg.stages
    assert (s1.name, s2.name) == ('stage1', 'stage2')
    assert s1.vehicle.inert_mass == 80.0 and s2.vehicle.inert_mass == 25.0
    assert s1.sequence.separation.time == 11.0 and s1.sequence.separation.upper_mass == 40.0
    assert s2.sequence.ignition.time == 12.0 and s2.sequence.despin_time == 11.5
    assert s2.sequence.jettisons[0].mass == 2.0 and s2.sequence.jettisons[0].time == 30.0
    assert cfg.vehicle is s1.vehicle
    with pytest.raises(ConfigError, match='StagedFlight'):
        Flight(cfg)                     # a multi-stage config never flies as one body


def test_upper_stage_starts_from_the_stack_state_exactly():
    staged = StagedFlight(load_config(SOLVER))
    staged.advance_to(10.999)
    m_before = staged.bodies[0].truth().mass          # coasting: constant mass
    staged.advance_to(11.0)
    lower, upper = staged.bodies
    a, b = lower.truth(), upper.truth()
    assert upper.t == lower.t == 11.0
    # the same state vector: identical position, velocity, attitude and rates
    assert a.r_ecef == b.r_ecef and a.v_ned == b.v_ned
    assert a.dcm_bn == b.dcm_bn and a.omega_b == b.omega_b
    assert abs(a.omega_b[0]) > 1.0                     # spinning (stage 1 fin cant)
    # masses: the stack (80 kg after burnout) splits into 40 + 40 kg exactly
    assert m_before == 80.0
    assert a.mass == m_before - 40.0 and b.mass == 25.0 + 15.0
    # momentum before = after (no separation impulse configured)
    p_before = [m_before * v for v in a.v_ned]
    p_after = [a.mass * va + b.mass * vb for va, vb in zip(a.v_ned, b.v_ned)]
    assert p_after == pytest.approx(p_before, rel=1e-15, abs=1e-12)


def test_a_separation_impulse_conserves_momentum_and_parts_the_bodies(tmp_path):
    # separation.delta_v 2.5 m/s: the bodies part at that speed along the stack's nose axis;
    # oracle: momentum before = after (to rounding) and the relative velocity is exactly
    # delta_v along body x (C^BN's first row in NED), with the split m_upper / m_stack
    import yaml
    data = yaml.safe_load(YAML.read_text())
    data['stages'][0]['separation'] = {'trigger': 'time', 'time': 7.0, 'delta_v': 2.5}
    p = tmp_path / 'kick.yaml'
    p.write_text(yaml.safe_dump(data))
    staged = StagedFlight(load_config(p))
    staged.advance_to(7.0 - 1e-9)
    before = staged.bodies[0].truth()
    staged.advance_to(7.0)
    a, b = (f.truth() for f in staged.bodies)
    m = before.mass
    assert (a.mass, b.mass) == pytest.approx((m - 27.0, 27.0), abs=1e-9)
    # 1 ns of flight between `before` and the split: the stack's acceleration (~g + drag)
    # moves its momentum by < 1e-6 kg m/s
    p_before = [m * v for v in before.v_ned]
    p_after = [a.mass * va + b.mass * vb for va, vb in zip(a.v_ned, b.v_ned)]
    assert p_after == pytest.approx(p_before, abs=1e-5)
    rel = [vb - va for va, vb in zip(a.v_ned, b.v_ned)]
    nose = a.dcm_bn[0]
    assert rel == pytest.approx([2.5 * x for x in nose], abs=1e-9)
    assert [va - v for va, v in zip(a.v_ned, before.v_ned)] == pytest.approx(
        [-2.5 * 27.0 / m * x for x in nose], abs=1e-6)
    assert a.r_ecef == b.r_ecef and a.dcm_bn == b.dcm_bn
    with pytest.raises(ConfigError, match='delta_v'):
        data['stages'][0]['separation']['delta_v'] = -1.0
        p.write_text(yaml.safe_dump(data))
        load_config(p)


def test_both_bodies_fly_to_their_own_landings(flown):
    staged, evs = flown
    assert staged.landed and [f.landed for f in staged.bodies] == [True, True]
    for body in ('stage1', 'stage2'):
        assert first(evs, body, 'apogee') and first(evs, body, 'landing')
        land = first(evs, body, 'landing')
        assert land.height == pytest.approx(20.0, abs=1e-6)
    assert first(evs, 'stage1', 'separation').t == 11.0
    assert first(evs, 'stage2', 'ignition').t == 12.0
    assert first(evs, 'stage2', 'burnout').t == pytest.approx(22.0, abs=1e-9)
    # the upper stage (a 34 km apogee) goes far above the spent stage (about 9.5 km)
    ap1 = first(evs, 'stage1', 'apogee').value
    ap2 = first(evs, 'stage2', 'apogee').value
    assert ap2 > 3.0 * ap1 and ap1 > 5000.0


@pytest.mark.parametrize('body, cds', [('stage1', 4.0), ('stage2', 1.5)])
def test_descent_rate_under_each_stage_parachute(flown, body, cds):
    # landing speed vs sqrt(2 m g / (rho CdS)); the body's own drag (C_A S <= 0.014 m^2,
    # 0.35 % of the canopy, its normal force when not aligned) and g's latitude
    # dependence (0.1 %): 1 %
    staged, evs = flown
    f = staged.body(body)
    land = first(evs, body, 'landing')
    rho = ambiance.Atmosphere(20.0).density[0]
    g = constants.GM / (constants.A - 21000.0 + 20.0) ** 2
    assert land.value == pytest.approx(math.sqrt(2.0 * f.truth().mass * g / (rho * cds)),
                                       rel=1e-2)


def test_despin_zeroes_the_roll_rate_and_it_stays_zero(flown):
    staged, evs = flown
    ev = first(evs, 'stage2', 'despin')
    assert ev.t == 11.5 and abs(ev.value) > 1.0        # spinning before the despin
    s2 = StagedFlight(load_config(SOLVER))
    s2.advance_to(11.5)
    assert s2.body('stage2').truth().omega_b[0] == 0.0
    # no fin cant on the upper stage and I_yy = I_zz: no roll moment, it stays despun
    for t in (11.7, 12.5, 15.0):
        s2.advance_to(t)
        assert abs(s2.body('stage2').truth().omega_b[0]) < 1e-9
    assert abs(s2.body('stage1').truth().omega_b[0]) > 1.0    # the spent stage still spins


def test_jettison_changes_the_mass_at_the_event_only():
    staged = StagedFlight(load_config(SOLVER))
    f = None
    for t in (29.0, 29.999999):
        staged.advance_to(t)
        f = staged.body('stage2')
        assert f.truth().mass == 25.0                    # after burnout, before the jettison
    before = f.truth()
    staged.advance_to(30.000001)
    after = f.truth()
    assert after.mass == 23.0
    # motion continuous across it: 2 us apart at ~700 m/s
    dist = math.dist(before.r_ecef, after.r_ecef)
    assert dist == pytest.approx(math.hypot(*before.v_ned) * 2e-6, rel=1e-3)
    staged.advance_to(60.0)
    assert f.truth().mass == 23.0
    ev = [e for e in f.events if e.name == 'jettison']
    assert len(ev) == 1 and ev[0].t == 30.0 and ev[0].value == 2.0


def vacuum_pole_config(tmp_path):
    """Return the two-stage config at the north pole: vertical, no aerodynamics, no chutes."""
    rocket = {'Constant CA|Constant CA [-]': 0.0, 'Constant CA|Constant BurnOut CA [-]': 0.0,
              'Constant CNa|Constant CNa [1/rad]': 0.0, 'Fin Cant Angle [deg]': 0.0}
    seq = {'Enable Parachute Open': False}
    return load_config(edited_copy(tmp_path, {
        'two_stage_config_solver.json': {'Launch Condition|Latitude [deg]': 90.0,
                                         'Launch Condition|Elevation [deg]': 90.0},
        'stage1_rocket.json': rocket, 'stage2_rocket.json': rocket,
        'stage1_sequence.json': seq, 'stage2_sequence.json': seq}))


def test_upper_stage_burn_and_apogee_against_rocket_and_energy_equations(tmp_path):
    cfg = vacuum_pole_config(tmp_path)
    staged = StagedFlight(cfg)
    staged.advance_to(12.0)
    up = staged.body('stage2')
    r_ign = constants.B + up.truth().height            # at the pole: r = b + h
    v_ign = -up.truth().v_ned[2]
    staged.advance_to(22.0)
    tr = up.truth()
    r_bo = constants.B + tr.height
    v_bo = -tr.v_ned[2]
    # rocket equation: dv = (T/mdot) ln(m0/m1) - g loss; g ~ GM/r^2 at the burn's mean
    # radius (g varies 0.4 % over the burn, quadratically: the mean-radius error <1e-3 m/s)
    g_mean = constants.GM / ((r_ign + r_bo) / 2.0) ** 2
    dv = 3000.0 / 1.5 * math.log(40.0 / 25.0) - g_mean * 10.0
    assert v_bo - v_ign == pytest.approx(dv, rel=1e-4)
    # vacuum energy: v^2/2 - GM/r conserved after burnout (the jettison changes no speed)
    r_apo = 1.0 / (1.0 / r_bo - v_bo * v_bo / (2.0 * constants.GM))
    evs = fly(staged)
    ap = first(evs, 'stage2', 'apogee')
    # apogee located to 1e-10 s; the integrator's rtol 1e-6 on a ~70 km rise: 1e-5
    assert ap.height - tr.height == pytest.approx(r_apo - r_bo, rel=1e-5)


def test_commands_validated_with_reasons(tmp_path):
    cfg = load_config(SOLVER)
    s1 = cfg.stages[0]
    by_command = dataclasses.replace(s1, sequence=dataclasses.replace(
        s1.sequence, separation=dataclasses.replace(s1.sequence.separation, trigger='command',
                                                    time=None, before_burnout=False)))
    cfg = dataclasses.replace(cfg, stages=(by_command, cfg.stages[1]))
    staged = StagedFlight(cfg, ignition_time=None)
    with pytest.raises(CommandError, match='on the pad'):
        staged.separate()
    with pytest.raises(CommandError, match='not separated yet'):
        staged.despin('stage2')
    with pytest.raises(CommandError, match='unknown stage'):
        staged.despin('stage9')
    staged.ignite('stage1')                           # launch: stage 1 lights on the pad
    staged.advance_to(5.0)
    with pytest.raises(CommandError, match='before burnout'):
        staged.separate()
    staged.advance_to(15.0)                           # no separation by time any more
    assert len(staged.bodies) == 1
    staged.separate()
    with pytest.raises(CommandError, match='every stage has separated'):
        staged.separate()
    with pytest.raises(CommandError, match='already separated'):
        staged.bodies[0].separate()
    up = staged.body('stage2')
    # its ignition time (12 s) has passed: it ignites at the separation
    assert up.t == 15.0 and up.phase == 'powered'
    assert [(e.name, e.t) for e in up.events] == [('ignition', 15.0)]
    staged.advance_to(15.5)
    assert up.truth().thrust == 3000.0
    with pytest.raises(CommandError, match='already ignited'):
        staged.ignite('stage2')
    with pytest.raises(CommandError, match='nothing of that name'):
        staged.jettison('stage2', 'nose')
    staged.jettison('stage2', 'fairing')
    with pytest.raises(CommandError, match='already jettisoned'):
        staged.jettison('stage2', 'fairing')
    evs = staged.advance_to(16.0)
    assert ('stage2', 'jettison', 'fairing') in [(b, e.name, e.detail) for b, e in evs]


def test_nonzero_initial_velocity_is_an_air_start(tmp_path):
    d = tmp_path / 's'
    shutil.copytree(Path(__file__).resolve().parent / 'data' / 'forrocket-sample', d)
    p = d / 'sample_config_solver.json'
    data = json.loads(p.read_text())
    data['Launch Condition'].update({'North Velocity [m/s]': 30.0, 'East Velocity [m/s]': -40.0,
                                     'Down Velocity [m/s]': 5.0})
    p.write_text(json.dumps(data))
    cfg = load_config(p)
    assert cfg.launch.initial_velocity_ned == (30.0, -40.0, 5.0)
    f = Flight(cfg)
    tr = f.truth()
    assert f.phase == 'powered'                       # ignites at 0 s, no rail
    assert tr.v_ned == pytest.approx((30.0, -40.0, 5.0), abs=1e-9)
    assert tr.omega_b == pytest.approx((0.0, 0.0, 0.0), abs=1e-3)   # the Earth's rate only
    f.advance_to(0.01)
    assert 'rail_clear' not in [e.name for e in f.events]


YAML = Path(__file__).resolve().parent.parent / 'config' / 'two_stage_rocket.yaml'


def test_yaml_two_stage_by_events():
    # separation 1 s after the booster's burnout, sustainer ignition 1.5 s after that
    cfg = load_config(YAML)
    booster, sustainer = cfg.stages
    assert booster.vehicle.inert_mass == 12.0 + 20.0 + 7.0     # its own + the sustainer
    assert booster.sequence.separation.upper_mass == 27.0
    assert cfg.avionics_stage == 1
    staged = StagedFlight(cfg)
    evs = fly(staged, dt=5.0)
    bo = first(evs, 'booster', 'burnout')
    sep = first(evs, 'booster', 'separation')
    assert sep.t == pytest.approx(bo.t + 1.0, abs=1e-9) and sep.detail == 'burnout'
    assert first(evs, 'sustainer', 'ignition').t == pytest.approx(sep.t + 1.5, abs=1e-9)
    assert first(evs, 'sustainer', 'despin').t == pytest.approx(13.0, abs=1e-9)
    assert staged.landed
    assert staged.carrier(cfg.avionics_stage) is staged.body('sustainer')


@pytest.mark.parametrize('change, words', [
    (lambda d: d.update(vehicle={}), 'give vehicle/engine/recovery in each stage'),
    (lambda d: d['stages'][1].update(separation={'trigger': 'time', 'time': 3.0}),
     'no stage above'),
    (lambda d: d['stages'][0].update(ignition={'trigger': 'time', 'time': 3.0}),
     'ignites on the pad'),
    (lambda d: d.update(avionics_stage='payload'), 'must be one of booster, sustainer'),
    (lambda d: d['stages'][0]['separation'].update(trigger='later'), 'must be one of'),
    (lambda d: d.update(stages=d['stages'][:1]), 'expected 2 .. 3 stages'),
    (lambda d: d['launch'].update(initial_velocity_ned=[1.0, 2.0]), 'north, east, down'),
])
def test_yaml_stage_errors_name_the_key(tmp_path, change, words):
    import yaml
    data = yaml.safe_load(YAML.read_text())
    change(data)
    p = tmp_path / 'bad.yaml'
    p.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=words):
        load_config(p)


def _pad_euler(tr, lat0, lon0):
    """Return 3-2-1 angles [rad] of the body relative to the launch pad's NED frame."""
    from forrocket_ros.core.frames import (dcm_ned_ecef, dcm_to_euler321, mat_mul,
                                           transpose)
    c = mat_mul(mat_mul(tr.dcm_bn, dcm_ned_ecef(tr.lat, tr.lon)),
                transpose(dcm_ned_ecef(lat0, lon0)))
    return dcm_to_euler321(c)


def test_program_attitude_follows_its_table(tmp_path):
    # ForRocket sample with a program: azimuth 270, roll 0, elevation 85 deg until 2 s, then
    # linearly to 65 deg at 10 s; active from 2 s to 10 s. Oracles: the table itself (the
    # attitude relative to the pad's NED frame, 1e-6 rad: integration between rows plus the
    # central differences of the rates) and Euler kinematics (roll 0, constant azimuth:
    # q = d(elevation)/dt, to the Earth's rate 7.3e-5 rad/s and 1e-6 of integration).
    d = tmp_path / 's'
    shutil.copytree(Path(__file__).resolve().parent / 'data' / 'forrocket-sample', d)
    (d / 'attitude.csv').write_text('t,az,el,roll\n0,270,85,0\n2,270,85,0\n10,270,65,0\n')
    for name, key in (('sample_param_rocket.json', None),
                      ('sample_sequence_of_event.json', 'Attitude Control')):
        p = d / name
        data = json.loads(p.read_text())
        data['Enable Program Attitude'] = True
        if key:
            data[key] = {'Start Time [s]': 2.0, 'End Time [s]': 10.0}
        p.write_text(json.dumps(data))
    cfg = load_config(d / 'sample_config_solver.json')
    prog = cfg.sequence.program
    assert prog.start == 2.0 and prog.end == 10.0 and prog.elevation[-1] == math.radians(65)
    f = Flight(cfg)
    lat0, lon0 = cfg.launch.latitude, cfg.launch.longitude
    for t in (2.5, 4.0, 6.0, 8.0, 9.9):
        f.advance_to(t)
        tr = f.truth()
        psi, theta, phi = _pad_euler(tr, lat0, lon0)
        el = 85.0 - 20.0 * (t - 2.0) / 8.0
        assert math.degrees(theta) == pytest.approx(el, abs=math.degrees(1e-6))
        assert math.degrees(psi) % 360.0 == pytest.approx(270.0, abs=math.degrees(1e-6))
        assert phi == pytest.approx(0.0, abs=1e-6)
        assert tr.omega_b[1] == pytest.approx(math.radians(-20.0 / 8.0), abs=1e-4)
        assert abs(tr.omega_b[0]) < 1e-4
    # after the end the free dynamics take over from the programmed state: no jump
    f.advance_to(10.0)
    a = _pad_euler(f.truth(), lat0, lon0)
    f.advance_to(10.001)
    b = _pad_euler(f.truth(), lat0, lon0)
    assert math.degrees(a[1]) == pytest.approx(65.0, abs=1e-4)
    assert abs(b[1] - a[1]) < 1e-4
    names = [(e.name, e.detail, e.t) for e in f.events if e.name == 'program']
    assert names == [('program', 'start', 2.0), ('program', 'end', 10.0)]


def test_yaml_program_attitude_on_the_sustainer(tmp_path):
    # the sustainer pitches from its separation attitude to elevation 60 deg, azimuth 270, in
    # 2 s after ignition and holds it to 12 s: relative to the pad's NED frame, 1e-6 rad
    import yaml
    data = yaml.safe_load(YAML.read_text())
    data['stages'][1]['program_attitude'] = {
        'time': [8.0, 10.0], 'azimuth_deg': [270.0, 270.0], 'elevation_deg': [80.0, 60.0],
        'roll_deg': [0.0, 0.0], 'start': 8.0, 'end': 12.0}
    p = tmp_path / 'prog.yaml'
    p.write_text(yaml.safe_dump(data))
    cfg = load_config(p)
    staged = StagedFlight(cfg)
    lat0, lon0 = cfg.launch.latitude, cfg.launch.longitude
    for t, el in ((9.0, 70.0), (10.5, 60.0), (11.9, 60.0)):
        staged.advance_to(t)
        psi, theta, phi = _pad_euler(staged.body('sustainer').truth(), lat0, lon0)
        assert math.degrees(theta) == pytest.approx(el, abs=math.degrees(1e-6))
        assert math.degrees(psi) % 360.0 == pytest.approx(270.0, abs=math.degrees(1e-6))
    # the booster is not programmed: it flies on freely
    psi, theta, phi = _pad_euler(staged.body('booster').truth(), lat0, lon0)
    assert abs(math.degrees(theta) - 60.0) > 1.0


def test_actions_timed_on_the_rail_happen_at_rail_clear(tmp_path):
    # separation, jettison and despin timed at 0.1 s (on the rail until ~0.43 s): they all
    # happen at rail clear, none is lost
    cfg = load_config(SOLVER)
    s1, s2 = cfg.stages
    seq = dataclasses.replace(
        s1.sequence, separation=dataclasses.replace(s1.sequence.separation, time=0.1),
        jettisons=(), despin_time=0.1)
    from forrocket_ros.core.sequence import Jettison
    seq = dataclasses.replace(seq, jettisons=(Jettison('cover', 1.0, 0.1),))
    cfg = dataclasses.replace(cfg, stages=(dataclasses.replace(s1, sequence=seq), s2))
    staged = StagedFlight(cfg)
    evs = staged.advance_to(1.0)
    rc = first(evs, 'stage1', 'rail_clear')
    assert rc.t > 0.1
    for name in ('separation', 'jettison', 'despin'):
        assert first(evs, 'stage1', name).t == rc.t
    assert len(staged.bodies) == 2 and staged.body('stage2').t == 1.0
    # stack 110 kg at ignition; at rail clear: 40 kg (upper) + 1 kg (cover) gone
    lower = staged.body('stage1').truth()
    assert lower.mass == pytest.approx(110.0 - 41.0 - 3.0 * 1.0, abs=1e-9)


def test_three_stages_each_to_its_own_landing(tmp_path):
    import copy
    import yaml
    data = yaml.safe_load(YAML.read_text())
    kick = copy.deepcopy(data['stages'][1])
    kick['name'] = 'kick'
    kick['vehicle']['mass'] = {'inert': 6.0, 'propellant': 2.0}
    kick['ignition'] = {'trigger': 'separation', 'delay': 0.5}
    kick['recovery'] = {'canopies': [{'name': 'kick_chute', 'cd_s': 1.0, 'trigger': 'apogee'}]}
    del kick['despin_time']
    data['stages'][1]['separation'] = {'trigger': 'burnout', 'delay': 2.0}
    data['stages'].append(kick)
    p = tmp_path / 'three.yaml'
    p.write_text(yaml.safe_dump(data))
    cfg = load_config(p)
    booster, sustainer, top = cfg.stages
    assert sustainer.vehicle.inert_mass == 20.0 + 8.0
    assert sustainer.sequence.separation.upper_mass == 8.0
    assert booster.vehicle.inert_mass == 12.0 + 27.0 + 8.0
    assert cfg.avionics_stage == 1            # as the file says (sustainer)
    staged = StagedFlight(cfg)
    evs = fly(staged, dt=10.0)
    assert staged.landed and staged.names == ['booster', 'sustainer', 'kick']
    sep2 = first(evs, 'sustainer', 'separation')
    assert sep2.t == pytest.approx(first(evs, 'sustainer', 'burnout').t + 2.0, abs=1e-9)
    assert first(evs, 'kick', 'ignition').t == pytest.approx(sep2.t + 0.5, abs=1e-9)
    assert staged.body('kick').truth().mass == pytest.approx(6.0, abs=1e-9)
    for body in staged.names:
        assert first(evs, body, 'landing').height == pytest.approx(20.0, abs=1e-6)
