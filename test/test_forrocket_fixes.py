"""
ForRocket files read as the reference program reads them: CG/CP files, forced apogee open.

Oracles: the program's own format reference (``02_input_style.md``: ``Xcg.csv`` and
``Xcp.csv`` column 2 in metres from the tail) and its reading of the parachute block
(``Enable Forced Apogee Open``: at apogee, ``Open Time`` ignored). A file-based CG/CP
table holding the sample's constants (1100 mm, 835 mm) must fly exactly the constant-block
flight: the same numbers reach the same physics, so the figures agree to the last digits.
A large canopy opening at once on a light vehicle (a stiff descent) must fly on: a trial
step whose derivative cannot be evaluated (outside the atmosphere's domain) is rejected and
shrunk; the descent rate then matches the closed-form terminal speed sqrt(2 m g/(rho CdS)).
"""
import json
import math

import ambiance
from conftest import copy_sample
from forrocket_ros import constants
from forrocket_ros.config.loader import load_config
from forrocket_ros.core.flight import Flight
from forrocket_ros.errors import ConfigError
import pytest
from rocket_cases import make_config

SOLVER = 'sample_config_solver.json'
ROCKET = 'sample_param_rocket.json'
SEQUENCE = 'sample_sequence_of_event.json'


def _edit(d, name, updates):
    path = d / name
    data = json.loads(path.read_text())
    for dotted, value in updates.items():
        node = data
        keys = dotted.split('|')
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    path.write_text(json.dumps(data))


def _with_cg_cp_files(d, cg_rows, cp_rows):
    (d / 'Xcg.csv').write_text('time [s],Xcg [m]\n' + ''.join(f'{t},{v}\n' for t, v in cg_rows))
    (d / 'Xcp.csv').write_text('Mach [-],Xcp [m]\n' + ''.join(f'{m},{v}\n' for m, v in cp_rows))
    _edit(d, ROCKET, {'Enable X-C.G. File': True, 'X-C.G. File|X-C.G. File Path': 'Xcg.csv',
                      'Enable X-C.P. File': True, 'X-C.P. File|X-C.P. File Path': 'Xcp.csv'})
    return d / SOLVER


def _apogee(cfg):
    f = Flight(cfg)
    t = 0.0
    while t < 100.0:
        t += 1.0
        for ev in f.advance_to(t):
            if ev.name == 'apogee':
                return ev, f
    raise AssertionError('no apogee')


def test_cg_cp_files_are_metres_and_fly_as_the_constant_blocks(tmp_path):
    d = copy_sample(tmp_path)
    const = load_config(d / SOLVER)
    path = _with_cg_cp_files(d, [(0.0, 1.1), (30.0, 1.1)], [(0.0, 0.835), (3.0, 0.835)])
    files = load_config(path)
    assert files.vehicle.x_cg.value(5.0, 0.5) == pytest.approx(1.1, abs=1e-15)
    assert files.vehicle.x_cp(0.7) == pytest.approx(0.835, abs=1e-15)
    ev_c, _ = _apogee(const)
    ev_f, _ = _apogee(files)
    # the same numbers: the same flight (tolerance only for float summation order)
    assert ev_f.t == pytest.approx(ev_c.t, rel=1e-12)
    assert ev_f.value == pytest.approx(ev_c.value, rel=1e-12)


def test_varying_cg_file_read_in_metres(tmp_path):
    d = copy_sample(tmp_path)
    path = _with_cg_cp_files(d, [(0.0, 1.53), (10.0, 1.62), (24.0, 2.19)],
                             [(0.0, 2.9), (0.4, 2.85), (3.0, 3.1)])
    v = load_config(path).vehicle
    assert v.x_cg.value(5.0, 0.0) == pytest.approx(1.575)       # linear between rows
    assert v.x_cg.value(99.0, 0.0) == pytest.approx(2.19)       # end value held
    assert v.x_cp(0.2) == pytest.approx(2.875)


@pytest.mark.parametrize('cg, cp, bad_file, words', [
    ([(0.0, 1100.0), (30.0, 1100.0)], [(0.0, 0.835), (3.0, 0.835)], 'Xcg.csv',
     'CG implausible'),                                                 # CG in mm
    ([(0.0, 1.1), (30.0, 1.1)], [(0.0, 835.0), (3.0, 835.0)], 'Xcp.csv',
     'CP implausible'),                                                 # CP in mm
    ([(0.0, 0.0011), (30.0, 0.0011)], [(0.0, 0.835), (3.0, 0.835)], 'Xcg.csv',
     'under 1%'),                                                       # CG in km
    ([(0.0, 1.1), (30.0, 1.1)], [(0.0, 0.000835), (3.0, 0.000835)], 'Xcp.csv',
     'under 1%'),                                                       # CP in km
])
def test_implausible_cg_cp_files_name_the_file(tmp_path, cg, cp, bad_file, words):
    d = copy_sample(tmp_path)
    path = _with_cg_cp_files(d, cg, cp)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert bad_file in msg and words in msg and ROCKET in msg, msg


def test_constant_cp_block_checked_too(tmp_path):
    d = copy_sample(tmp_path)
    _edit(d, ROCKET, {'Constant X-C.P.|Constant X-C.P. from BodyTail [mm]': 835000.0})
    with pytest.raises(ConfigError, match='CP implausibly far'):
        load_config(d / SOLVER)


def test_forced_apogee_open_ignores_open_time(tmp_path):
    # Open Time 30 s, apogee later: the primary opens at apogee, never at 30 s.
    d = copy_sample(tmp_path)
    _edit(d, SEQUENCE, {'Enable Parachute Open': True, 'Parachute|Open Time [s]': 30.0,
                        'Parachute|Enable Forced Apogee Open': True})
    cfg = load_config(d / SOLVER)
    assert cfg.recovery.canopies[0].triggers == ('apogee',)
    apogee, f = _apogee(cfg)
    assert apogee.t > 30.0
    deploys = [e for e in f.events if e.name == 'deploy']
    assert [(e.detail, e.t) for e in deploys] == [('primary', apogee.t)]
    # without the forced apogee open the same file opens at Open Time
    _edit(d, SEQUENCE, {'Parachute|Enable Forced Apogee Open': False})
    cfg = load_config(d / SOLVER)
    f = Flight(cfg)
    f.advance_to(31.0)
    assert [(e.detail, e.t) for e in f.events if e.name == 'deploy'] == \
        [('primary', pytest.approx(30.0, abs=1e-9))]


@pytest.mark.parametrize('inert, cds, t_open', [
    (12.0, 15.6, 40.0),      # the reported case: ~15 kg, 15.6 m^2 at once, in the descent
    (12.0, 1000.0, 40.0),    # the largest Cd*S the config allows
    (0.5, 1000.0, 8.0),      # ... on a 3.5 kg vehicle, opened in the ascent near max speed
])
def test_instant_large_canopy_on_a_light_vehicle_flies_on(inert, cds, t_open):
    # Before the fix, (12 kg, 15.6 m^2, 40 s) ended with "us1976: height -5.6e6 m is not a
    # finite height": a too-long trial step left the atmosphere's domain.
    cfg = make_config(vehicle__mass={'inert': inert, 'propellant': 3.0},
                      recovery={'canopies': [{'name': 'big', 'cd_s': cds, 'trigger': 'time',
                                              'time': t_open}]})
    f = Flight(cfg, ignition_time=0.0)
    f.advance_to(t_open + 30.0)
    tr = f.truth()
    assert f.phase == 'descent'
    assert all(math.isfinite(v) for v in tr.v_ned + tr.pos_enu)
    # terminal speed: body drag (C_A S ~ 0.009 m^2, <= 0.06 % of the canopy), g's latitude
    # dependence (0.1 %) and the slow change of density during the descent: 0.5 %
    rho = ambiance.Atmosphere(tr.height).density[0]
    g = constants.GM / (constants.A - 21000.0 + tr.height) ** 2
    v_t = math.sqrt(2.0 * tr.mass * g / (rho * cds))
    assert tr.v_ned[2] == pytest.approx(v_t, rel=5e-3)
