"""
Fault injection (config.faults, sensors.faults, simulation.faults, Flight fault hooks).

Each fault's effect is checked against its definition: sensor faults sample by sample
against the same seeded run without the fault (the fault layer never shifts the sensors'
noise streams, so every other sample is identical); recovery faults against closed forms
(terminal descent rate sqrt(2 m g / (rho Cd S f))) and against the same vehicle without
the canopy; motor faults against the same vehicle configured with the faulty motor.
Tolerances are stated where they are used.
"""
import dataclasses
import math

from conftest import REPO
from forrocket_ros.config.faults import fault_from_mapping, fault_plan_from_mapping
from forrocket_ros.config.loader import load_config
from forrocket_ros.config.yaml_reader import config_from_mapping
from forrocket_ros.core.flight import Flight
from forrocket_ros.core.state import Event
from forrocket_ros.errors import CommandError, ConfigError
from forrocket_ros.sensors.samples import BaroSample, GnssSample, ImuSample, MagSample
from forrocket_ros.simulation.faults import draw_plan, FaultRunner
from forrocket_ros.simulation.loop import Simulation
import pymap3d
import pytest
import yaml

G0 = 9.80665
# only the barometer, GNSS and magnetometer (the IMU at 1 kHz would make each run ~10x slower)
FAST_SENSORS = {'imu': {'enabled': False}}


def rocket(faults=None, sensors=None, **edits):
    """Return the bundled rocket's mapping with ``faults``/``sensors`` and section edits."""
    data = yaml.safe_load((REPO / 'config' / 'default_rocket.yaml').read_text())
    if faults is not None:
        data['faults'] = faults
    if sensors is not None:
        data['sensors'] = sensors
    for key, value in edits.items():
        section, name = key.split('__')
        data[section][name] = value
    return data


def config_of(data):
    return config_from_mapping(data, 'test.yaml', REPO / 'config')


def run(config, t_end, seed=3, step=0.5, **kw):
    """Run a Simulation to t_end [s] (or landing); return its outputs (items)."""
    sim = Simulation(config, seed=seed, ignition_time=0.0, **kw)
    out = []
    t = 0.0
    while t < t_end and not sim.landed:
        t = min(t + step, t_end)
        out.extend(o.item for o in sim.advance_to(t))
    return out


def of_type(items, typ):
    return [x for x in items if type(x) is typ]


def events(items, name=None):
    return [e for e in of_type(items, Event) if name is None or e.name == name]


# --------------------------------------------------------------------------- the plan
def test_the_config_reads_a_fault_plan():
    cfg = config_of(rocket(faults=[
        {'id': 'stuck', 'target': 'baro', 'kind': 'stuck', 'trigger': {'event': 'apogee'},
         'duration': 2.0},
        {'target': 'recovery', 'canopy': 'drogue', 'kind': 'partial', 'fraction': 0.4},
        {'target': 'accel', 'kind': 'bias', 'value': [1, 2, 3],
         'trigger': {'altitude': 100.0, 'direction': 'ascending'}},
        {'target': 'motor', 'kind': 'delayed_ignition', 'delay': 1.5, 'trigger': 'command'}]))
    f = cfg.faults.faults
    assert [x.id for x in f] == ['stuck', 'fault1', 'fault2', 'fault3']
    assert f[0].trigger.kind == 'event' and f[0].duration == 2.0
    assert f[1].fraction == 0.4 and f[1].duration == math.inf
    assert f[2].value == (1.0, 2.0, 3.0) and f[2].trigger.direction == 'ascending'
    assert f[3].trigger.kind == 'command' and f[3].delay == 1.5


@pytest.mark.parametrize('entry, key, words', [
    ({'target': 'baro', 'kind': 'melt'}, 'faults[0].kind', 'must be one of'),
    ({'target': 'lidar', 'kind': 'off'}, 'faults[0].target', 'must be one of'),
    ({'target': 'recovery', 'canopy': 'reefed', 'kind': 'fail'}, 'faults[0].canopy',
     'unknown canopy'),
    ({'target': 'recovery', 'canopy': 'drogue', 'kind': 'fail', 'duration': 1.0},
     'faults[0].duration', 'permanent'),
    ({'target': 'baro', 'kind': 'stuck', 'trigger': {'time': 1, 'event': 'apogee'}},
     'faults[0].trigger', 'exactly one'),
    ({'target': 'baro', 'kind': 'stuck', 'trigger': {'event': 'apogees'}},
     'faults[0].trigger.event', 'must be one of'),
    ({'target': 'accel', 'kind': 'bias', 'value': [1, 2]}, 'faults[0].value', '3 numbers'),
    ({'target': 'accel', 'kind': 'bias', 'value': [1, 2, 1e9]}, 'faults[0].value.2', '<='),
    ({'target': 'gnss', 'kind': 'saturate', 'limit': 1.0}, 'faults[0].kind', 'must be one'),
    ({'target': 'baro', 'kind': 'noise', 'sigma': -1.0}, 'faults[0].sigma', '> 0'),
    ({'target': 'baro', 'kind': 'stuck', 'sigma': 1.0}, 'faults[0].sigma', 'unknown key'),
    ({'target': 'baro', 'kind': 'saturate'}, 'faults[0].min', 'min and/or max'),
    ({'target': 'recovery', 'canopy': 'drogue', 'kind': 'partial', 'fraction': 1.0},
     'faults[0].fraction', '< 1'),
])
def test_a_bad_fault_names_its_key(entry, key, words):
    with pytest.raises(ConfigError) as err:
        config_of(rocket(faults=[entry]))
    assert err.value.key == key, err.value
    assert words in err.value.reason, err.value


def test_duplicate_ids_and_non_lists_are_refused():
    with pytest.raises(ConfigError, match=r'faults\[1\]\.id'):
        fault_plan_from_mapping([{'id': 'a', 'target': 'baro', 'kind': 'off'},
                                 {'id': 'a', 'target': 'mag', 'kind': 'off'}])
    with pytest.raises(ConfigError, match='list of faults'):
        fault_plan_from_mapping({'target': 'baro'})


# --------------------------------------------------------------------------- sensor faults
def test_stuck_barometer_repeats_the_last_reading_exactly():
    cfg = config_of(rocket(sensors=FAST_SENSORS, faults=[
        {'target': 'baro', 'kind': 'stuck', 'trigger': {'time': 10.0}, 'duration': 2.0}]))
    baro = of_type(run(cfg, 14.0), BaroSample)
    eps = 1e-6      # sample instants are k / rate in floating point (9.99999999999998)
    before = [s for s in baro if s.t < 10.0 - eps][-1]
    held = [s for s in baro if 10.0 - eps <= s.t < 12.0 - eps]
    after = [s for s in baro if s.t >= 12.0 - eps]
    assert len(held) == 100           # 2 s at 50 Hz: none dropped
    for s in held:
        assert (s.pressure, s.temperature, s.pressure_altitude) == \
            (before.pressure, before.temperature, before.pressure_altitude)
    assert [s.t for s in held] == pytest.approx([10.0 + k / 50.0 for k in range(100)],
                                                abs=eps)      # fresh stamps
    assert after[0].pressure != before.pressure   # the vehicle climbs ~200 m/s: it moved
    ev = events(run(cfg, 14.0))
    assert [e.name for e in ev if e.name.startswith('fault')] == ['fault', 'fault_cleared']


def test_sensor_faults_change_only_what_they_define():
    bias = (0.5, -1.25, 2.0)
    plan = [{'target': 'mag', 'kind': 'bias', 'value': [1e-6, 0, -2e-6],
             'trigger': {'time': 3.0}},
            {'target': 'gnss', 'kind': 'bias', 'value': [10.0, -5.0, 2.0],
             'trigger': {'time': 3.0}},
            {'target': 'baro', 'kind': 'spike', 'value': 3000.0,
             'trigger': {'event': 'burnout'}, 'duration': 0.1},
            {'target': 'accel', 'kind': 'bias', 'value': list(bias),
             'trigger': {'time': 1.0}, 'duration': 0.5}]
    base = config_of(rocket())
    faulty = config_of(rocket(faults=plan))
    a = run(base, 7.0)
    b = run(faulty, 7.0)
    ia, ib = of_type(a, ImuSample), of_type(b, ImuSample)
    assert len(ia) == len(ib) == 7001
    for x, y in zip(ia, ib):
        if 1.0 - 1e-6 <= x.t < 1.5 - 1e-6:
            # the bias exactly (to the rounding of one addition of ~300 m/s^2 values)
            for k in range(3):
                assert y.accel[k] - x.accel[k] == pytest.approx(bias[k], abs=1e-12)
            assert y.gyro == x.gyro
        else:
            assert y == x
    ma, mb = of_type(a, MagSample), of_type(b, MagSample)
    for x, y in zip(ma, mb):
        d = [q - p for p, q in zip(x.field, y.field)]
        assert d == (pytest.approx([1e-6, 0, -2e-6], abs=1e-18) if x.t >= 3.0 - 1e-6
                     else [0, 0, 0])
    ga, gb = of_type(a, GnssSample), of_type(b, GnssSample)
    checked = 0
    for x, y in zip(ga, gb):
        if x.t_available >= 3.0 - 1e-6 and x.fix:      # faults act on the fixes output
            # independent geodesy: pymap3d's NED of the faulty fix about the nominal one;
            # the first-order offset is good to (10 m)^2 / 6.4e6 m ~ 2e-5 m
            n, e, d = pymap3d.geodetic2ned(y.lat, y.lon, y.height, x.lat, x.lon, x.height)
            assert (n, e, d) == pytest.approx((10.0, -5.0, 2.0), abs=1e-3)
            checked += 1
        else:
            assert y == x
    assert checked > 30
    ba, bb = of_type(a, BaroSample), of_type(b, BaroSample)
    burnout = events(b, 'burnout')[0].t
    spiked = [y.t for x, y in zip(ba, bb) if y.pressure != x.pressure]
    assert spiked and all(burnout <= t < burnout + 0.1 + 1e-9 for t in spiked)
    for x, y in zip(ba, bb):
        if y.t in spiked:
            assert y.pressure - x.pressure == pytest.approx(3000.0, abs=1e-9)
    # the flight itself is untouched by sensor faults
    assert [(e.name, e.t) for e in events(a)] == \
        [(e.name, e.t) for e in events(b) if not e.name.startswith('fault')]


def test_off_noise_and_saturation():
    cfg = config_of(rocket(faults=[
        {'target': 'baro', 'kind': 'off', 'trigger': {'time': 1.0}, 'duration': 1.0},
        {'target': 'mag', 'kind': 'noise', 'sigma': 1e-5, 'trigger': {'time': 0.0}},
        {'target': 'accel', 'kind': 'saturate', 'limit': 50.0,
         'trigger': {'event': 'ignition'}},
        {'target': 'baro', 'kind': 'saturate', 'max': 100000.0, 'trigger': {'time': 0.0}}]))
    base = run(config_of(rocket()), 3.0)
    out = run(cfg, 3.0)
    baro = of_type(out, BaroSample)
    assert not [s for s in baro if 1.0 - 1e-6 <= s.t < 2.0 - 1e-6]
    assert len(baro) == len(of_type(base, BaroSample)) - 50
    assert max(s.pressure for s in baro) <= 100000.0
    imu = [s for s in of_type(out, ImuSample) if 0.1 < s.t]
    assert max(abs(c) for s in imu for c in s.accel) == 50.0
    assert all(s.accel_saturated for s in imu if max(abs(c) for c in s.accel) == 50.0)
    # noise: the difference to the nominal run is N(0, sigma): its sample standard deviation
    # over 3 x 300 draws is within 3 standard errors (sigma / sqrt(2 n) ~ 2.4 %) of sigma
    d = [q - p for x, y in zip(of_type(base, MagSample), of_type(out, MagSample))
         for p, q in zip(x.field, y.field)]
    n = len(d)
    mean = sum(d) / n
    sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (n - 1))
    assert n == 903
    assert sd == pytest.approx(1e-5, rel=3.0 / math.sqrt(2 * n))
    assert abs(mean) < 3.0 * 1e-5 / math.sqrt(n)


def test_a_seeded_fault_plan_reproduces_bit_for_bit():
    plan = [{'id': 'n', 'target': 'baro', 'kind': 'noise', 'sigma': 20.0,
             'trigger': {'event': 'rail_clear'}},
            {'id': 's', 'target': 'mag', 'kind': 'spike', 'value': [1e-5, 0, 0],
             'probability_per_sample': 0.3, 'trigger': {'time': 0.5}},
            {'id': 'maybe', 'target': 'recovery', 'canopy': 'drogue', 'kind': 'fail',
             'probability': 0.5}]
    cfg = config_of(rocket(faults=plan, sensors=FAST_SENSORS))
    a = run(cfg, 4.0, seed=11)
    b = run(cfg, 4.0, seed=11)
    assert a == b
    c = run(cfg, 4.0, seed=12)
    assert of_type(a, BaroSample) != of_type(c, BaroSample)
    # a reset replays the same faults and noise
    sim = Simulation(cfg, seed=11, ignition_time=0.0)
    first = [o.item for o in sim.advance_to(4.0)]
    sim.reset()
    again = [o.item for o in sim.advance_to(sim.t + 4.0)]
    strip = [x for x in first if not (type(x) is Event and x.name == 'reset')]
    assert [x for x in again if type(x) is not Event] == \
        [x for x in strip if type(x) is not Event]
    # the spike fault's draws do not depend on the other faults (own stream per id)
    only = config_of(rocket(faults=plan[1:2], sensors=FAST_SENSORS))
    assert of_type(run(only, 4.0, seed=11), MagSample) == of_type(a, MagSample)


def test_draw_plan_keeps_each_fault_with_its_probability():
    plan = fault_plan_from_mapping([
        {'id': 'always', 'target': 'baro', 'kind': 'off'},
        {'id': 'five', 'target': 'recovery', 'canopy': 'd', 'kind': 'fail',
         'probability': 0.05}])
    kept = [draw_plan(plan, seed) for seed in range(2000)]
    assert all(p.by_id('always') for p in kept)
    n = sum(1 for p in kept if p.by_id('five'))
    # binomial(2000, 0.05): mean 100, sd 9.7; 4 sd bounds
    assert 61 <= n <= 139, n
    assert [bool(draw_plan(plan, 7).by_id('five')) for _ in range(3)] == \
        [bool(kept[7].by_id('five'))] * 3


# --------------------------------------------------------------------------- recovery faults
def fly_to_landing(config, **kw):
    flight = Flight(config, ignition_time=0.0)
    runner = FaultRunner(config.faults, 0, sensors=None)
    runner.start(flight)
    states = []
    t = 0.0
    while not flight.landed and t < 2000.0:
        t = min(runner.next_time(), t + 0.05)
        flight.advance_to(t)
        runner.update()
        states.append(flight.truth())
    return flight, states


def test_a_failed_drogue_gives_the_ballistic_descent():
    data = rocket(faults=[{'target': 'recovery', 'canopy': 'drogue', 'kind': 'fail'},
                          {'target': 'recovery', 'canopy': 'main', 'kind': 'fail'}])
    failed, fs = fly_to_landing(config_of(data))
    bare = dict(data)
    bare.pop('faults')
    bare['recovery'] = {'canopies': []}
    ballistic, bs = fly_to_landing(config_of(bare))
    names = [e.name for e in failed.events]
    assert 'deploy' in names and 'open' not in names
    lf = [e for e in failed.events if e.name == 'landing'][0]
    lb = [e for e in ballistic.events if e.name == 'landing'][0]
    # the same vehicle with no canopy at all: only the integrator restarts at the two
    # deployments differ (rtol 1e-6 per step), so the landing agrees to 1e-4
    assert lf.t == pytest.approx(lb.t, rel=1e-4)
    assert lf.value == pytest.approx(lb.value, rel=1e-4)
    assert lf.value > 100.0       # ballistic: far above any canopy's descent rate


def descent_rate(states, height):
    """Return (|v_down| [m/s], Truth) where the descent passes ``height`` [m ellipsoid]."""
    for a, b in zip(states, states[1:]):
        if a.phase == 'descent' and a.height >= height > b.height:
            return a.v_ned[2], a
    raise AssertionError(f'no descent through {height} m')


@pytest.mark.parametrize('fraction', [0.3, 0.6])
def test_partial_inflation_descends_at_the_rate_of_the_fraction(fraction):
    data = rocket(faults=[
        {'target': 'recovery', 'canopy': 'drogue', 'kind': 'partial', 'fraction': fraction},
        {'target': 'recovery', 'canopy': 'main', 'kind': 'fail'}])
    cfg = config_of(data)
    flight, states = fly_to_landing(cfg)
    cd_s = cfg.recovery.canopies[0].cd_s
    vehicle = cfg.vehicle
    for h in (3000.0, 1500.0, 500.0):
        v, tr = descent_rate(states, h)
        g = math.sqrt(sum(x * x for x in tr.gravity_ned))
        # terminal rate sqrt(2 m g / (rho Cd S f)): 2.1 % (f = 0.3) and 1.2 % (0.6) above the
        # measured rate, because the body's own drag adds to the canopy's. With it (nose
        # down, alpha ~ 1e-4 rad: C_A,burnout(M) S = 0.0092 m^2) the rest is the quasi-steady
        # lag of falling into denser air, v / v_t - 1 ~ v_t^2 / (4 g H_rho) <= 0.6 % at
        # 50 m/s (H_rho ~ 10 km); measured 0.14 .. 0.56 %, asserted within 1 %
        assert v == pytest.approx(math.sqrt(2.0 * tr.mass * g / (
            tr.density * cd_s * fraction)), rel=0.025)
        body = vehicle.ca_burnout(tr.mach) * vehicle.reference_area
        v_closed = math.sqrt(2.0 * tr.mass * g / (tr.density * (cd_s * fraction + body)))
        assert v == pytest.approx(v_closed, rel=0.01), (h, v, v_closed)
        assert v > v_closed        # the lag is always above the terminal rate


def test_a_late_canopy_and_a_line_break():
    data = rocket(faults=[
        {'target': 'recovery', 'canopy': 'drogue', 'kind': 'late', 'delay': 4.0},
        {'target': 'recovery', 'canopy': 'main', 'kind': 'line_break'}])
    cfg = config_of(data)
    flight, states = fly_to_landing(cfg)
    ev = {(e.name, e.detail): e for e in flight.events}
    drogue = cfg.recovery.canopies[0]
    assert ev[('open', 'drogue')].t == pytest.approx(
        ev[('deploy', 'drogue')].t + drogue.ejection_delay + 4.0 + drogue.inflation_time,
        abs=1e-9)
    # the main breaks away as it opens: the landing is at the drogue-only rate
    v, tr = descent_rate(states, cfg.launch.ground_height + 100.0)
    g = math.sqrt(sum(x * x for x in tr.gravity_ned))
    body = cfg.vehicle.ca_burnout(tr.mach) * cfg.vehicle.reference_area
    # drogue + body drag, as in the partial-inflation test (1 %)
    assert v == pytest.approx(math.sqrt(2.0 * tr.mass * g / (tr.density * (
        drogue.cd_s + body))), rel=0.01)


def test_line_break_after_opening_loses_the_canopy_at_once():
    cfg = config_of(rocket(faults=[
        {'target': 'recovery', 'canopy': 'drogue', 'kind': 'line_break',
         'trigger': {'event': 'open', 'detail': 'drogue', 'delay': 5.0}},
        {'target': 'recovery', 'canopy': 'main', 'kind': 'fail'}]))
    flight, states = fly_to_landing(cfg)
    t_open = [e.t for e in flight.events if e.name == 'open'][0]
    fault = [e for e in flight.events if e.name == 'fault' and 'line_break' in e.detail][0]
    assert fault.t == pytest.approx(t_open + 5.0, abs=0.05)
    landing = [e for e in flight.events if e.name == 'landing'][0]
    assert landing.value > 100.0          # ballistic after the break


# --------------------------------------------------------------------------- motor faults
def apogee_of(config):
    flight, _ = fly_to_landing(config)
    return [e for e in flight.events if e.name == 'apogee'][0]


def test_thrust_scale_from_the_start_is_the_scaled_motor():
    data = rocket()
    scaled = rocket(faults=[{'target': 'motor', 'kind': 'thrust_scale', 'value': 0.8}])
    table = dict(data['engine']['thrust_curve'])
    table['thrust'] = [0.8 * x for x in table['thrust']]
    reference = rocket(engine__thrust_curve=table)   # mass flow is proportional: unchanged
    a, b = apogee_of(config_of(scaled)), apogee_of(config_of(reference))
    # the same physics by two paths (0.8 T(t) vs (0.8 T)(t)): rounding only
    assert a.t == pytest.approx(b.t, rel=1e-7) and a.value == pytest.approx(b.value, rel=1e-7)
    assert a.value < apogee_of(config_of(data)).value * 0.9


def test_misalignment_step_from_the_start_is_the_misaligned_motor():
    a = apogee_of(config_of(rocket(faults=[
        {'target': 'motor', 'kind': 'misalignment', 'y_deg': 0.5, 'z_deg': -0.25}])))
    b = apogee_of(config_of(rocket(engine__misalignment_y_deg=0.5,
                                   engine__misalignment_z_deg=-0.25)))
    assert a.t == b.t and a.value == b.value


def test_early_burnout_and_delayed_ignition():
    cfg = config_of(rocket(faults=[
        {'target': 'motor', 'kind': 'delayed_ignition', 'delay': 2.0},
        {'target': 'motor', 'kind': 'early_burnout', 'trigger': {'event': 'ignition',
                                                                 'delay': 2.5}}]))
    flight, states = fly_to_landing(cfg)
    ev = {e.name: e for e in flight.events}
    assert ev['ignition'].t == pytest.approx(2.0, abs=1e-12)
    assert ev['burnout'].t == pytest.approx(4.5, abs=1e-9) and ev['burnout'].detail == 'fault'
    # the propellant left is what the table had not burnt after 2.5 s
    model = flight.model
    at = [s for s in states if s.t >= 4.5][0]
    assert at.mass == pytest.approx(cfg.vehicle.inert_mass + model.m_prop0 - model.burnt(2.5),
                                    rel=1e-12)


def test_delayed_ignition_after_a_launch_command():
    cfg = config_of(rocket())
    flight = Flight(cfg, ignition_time=None)
    flight.advance_to(1.0)
    flight.engine_fault('delayed_ignition', 0.75)
    flight.launch()
    with pytest.raises(CommandError, match='delayed'):
        flight.launch()
    flight.advance_to(3.0)
    ev = {e.name: e.t for e in flight.events}
    assert ev['launch'] == 1.0 and ev['ignition'] == pytest.approx(1.75, abs=1e-12)


# --------------------------------------------------------------------------- commands
def test_run_time_commands_and_refusals():
    cfg = config_of(rocket(sensors=FAST_SENSORS, faults=[
        {'id': 'armed', 'target': 'baro', 'kind': 'off', 'trigger': 'command'}]))
    sim = Simulation(cfg, seed=1, ignition_time=0.0)
    sim.advance_to(1.0)
    assert 'baro bias' in sim.inject_fault({'id': 'b', 'target': 'baro', 'kind': 'bias',
                                            'value': 100.0})
    for spec, words in [({'target': 'baro', 'kind': 'melt'}, 'kind'),
                        ({'target': 'recovery', 'canopy': 'x', 'kind': 'fail'}, 'unknown'),
                        ({'id': 'b', 'target': 'mag', 'kind': 'off'}, 'already used'),
                        ({'fire': 'nothing'}, 'armed: armed'),
                        ({'clear': 'nope'}, 'no such active'),
                        ({'target': 'motor', 'kind': 'delayed_ignition', 'delay': 1.0},
                         'ignited'),
                        ('not a mapping', 'mapping')]:
        with pytest.raises(CommandError, match=words):
            sim.inject_fault(spec)
    sim.inject_fault({'fire': 'armed'})
    out = [o.item for o in sim.advance_to(2.0)]
    assert not of_type(out, BaroSample)
    sim.inject_fault({'clear': 'armed'})
    sim.inject_fault({'clear': 'b'})
    out = [o.item for o in sim.advance_to(3.0)]
    assert len(of_type(out, BaroSample)) == 50
    names = [e.detail.split(':')[0] + ' ' + e.name for e in events(out) + [
        e for e in sim.flight.events if e.name.startswith('fault')]]
    assert 'armed fault_cleared' in names and 'b fault' in names


def test_a_fault_impossible_at_its_trigger_is_an_event():
    cfg = config_of(rocket(sensors=FAST_SENSORS, faults=[
        {'id': 'late', 'target': 'recovery', 'canopy': 'drogue', 'kind': 'fail',
         'trigger': {'event': 'open', 'detail': 'drogue'}}]))
    out = run(cfg, 40.0)
    rejected = events(out, 'fault_rejected')
    assert len(rejected) == 1 and 'already deployed' in rejected[0].detail
    assert events(out, 'open')


def test_fault_from_mapping_bounds_the_id():
    with pytest.raises(ConfigError, match='id'):
        fault_from_mapping({'id': 'x' * 65, 'target': 'baro', 'kind': 'off'})
    with pytest.raises(ConfigError, match='id'):
        fault_from_mapping({'id': 'a b', 'target': 'baro', 'kind': 'off'})


def test_no_plan_costs_nothing_in_the_outputs():
    cfg = config_of(rocket(sensors=FAST_SENSORS))
    assert cfg.faults is not None and not cfg.faults
    plain = dataclasses.replace(cfg, faults=None)
    assert run(cfg, 3.0) == run(plain, 3.0)
    assert load_config(None).faults is not None


def test_a_fault_can_follow_another_fault():
    cfg = config_of(rocket(sensors=FAST_SENSORS, faults=[
        {'id': 'first', 'target': 'baro', 'kind': 'bias', 'value': 10.0,
         'trigger': {'time': 0.5}, 'duration': 0.2},
        {'id': 'second', 'target': 'mag', 'kind': 'off',
         'trigger': {'event': 'fault', 'detail': 'first', 'delay': 0.3}}]))
    ev = [(e.detail.split(':')[0], e.name, e.t) for e in events(run(cfg, 2.0))
          if e.name.startswith('fault')]
    assert [x[:2] for x in ev] == [('first', 'fault'), ('first', 'fault_cleared'),
                                   ('second', 'fault')]
    assert ev[2][2] == pytest.approx(0.8, abs=1e-6)


def test_stuck_gyro_holds_only_the_gyro_and_gnss_off_and_stuck():
    cfg = config_of(rocket(faults=[
        {'target': 'gyro', 'kind': 'stuck', 'trigger': {'time': 1.0}},
        {'target': 'gnss', 'kind': 'off', 'trigger': {'time': 0.5}, 'duration': 0.5},
        {'target': 'gnss', 'kind': 'stuck', 'trigger': {'time': 1.5}}]))
    base, out = run(config_of(rocket()), 2.5), run(cfg, 2.5)
    imu = [s for s in of_type(out, ImuSample) if s.t >= 1.0 - 1e-6]
    nominal = {round(s.t, 6): s for s in of_type(base, ImuSample)}
    assert len({s.gyro for s in imu}) == 1          # the rocket rolls: nominally it varies
    assert len({nominal[round(s.t, 6)].gyro for s in imu}) > 100
    assert all(s.accel == nominal[round(s.t, 6)].accel for s in imu)
    gnss = of_type(out, GnssSample)
    assert not [s for s in gnss if 0.5 - 1e-6 <= s.t_available < 1.0 - 1e-6]
    held = [s for s in gnss if s.t_available >= 1.5 - 1e-6]
    assert len(held) >= 9 and len({(s.lat, s.lon, s.height, s.vel_ned) for s in held}) == 1
    assert len({s.t for s in held}) == len(held)
