"""
ForRocket's own input files, read as the reference program reads them (model.md).

The sample must load unchanged; modified copies in a temporary directory check the
interpretation rules and that each unsupported, enabled feature (and each bad value) is a
ConfigError naming the file and the key.
"""
import json
import math

from conftest import copy_sample, SAMPLE_DIR
from forrocket_ros.config.loader import load_config
from forrocket_ros.errors import ConfigError
import pytest

SOLVER = 'sample_config_solver.json'


@pytest.fixture
def sample_copy(tmp_path):
    """Copy the sample into tmp_path/sample; return an editor edit(file, dotted, value)."""
    d = copy_sample(tmp_path)

    def edit(name, dotted=None, value=None, delete=False):
        path = d / name
        data = json.loads(path.read_text())
        if dotted is not None:
            node = data
            keys = dotted if isinstance(dotted, tuple) else dotted.split('.')
            for k in keys[:-1]:
                node = node[k]
            if delete:
                del node[keys[-1]]
            else:
                node[keys[-1]] = value
        path.write_text(json.dumps(data))
        return d / SOLVER
    edit.dir = d
    return edit


def test_sample_values_as_the_reference_program_reads_them():
    cfg = load_config(SAMPLE_DIR / SOLVER)
    la, ve, en = cfg.launch, cfg.vehicle, cfg.engine
    assert cfg.name == 'sample'
    assert math.degrees(la.latitude) == pytest.approx(40.242865)
    assert math.degrees(la.azimuth) == pytest.approx(270.0)
    assert la.height == la.ground_height == 20.0
    assert la.rail_length == 5.0 and la.rail_friction == 0.2      # 0.2 m g cos(elevation)
    assert la.ignition_time == 0.0
    # mm -> m
    assert ve.diameter == pytest.approx(0.18) and ve.length == pytest.approx(3.9)
    assert ve.x_cg.value(0.0, 1.0) == pytest.approx(1.1)
    assert ve.x_cp(0.5) == pytest.approx(0.835) and ve.x_thrust == pytest.approx(0.3)
    assert (ve.inertia_yaw.full, ve.inertia_pitch.full, ve.inertia_roll.full) == (45, 45, 0.5)
    assert (ve.inert_mass, ve.propellant_mass) == (52.5, 41.0)
    # header row skipped: first data row (Mach 0, CA 4.9) is kept, as the program does
    assert ve.ca(0.0) == pytest.approx(4.9) and ve.ca(0.1) == pytest.approx(0.3659)
    assert ve.ca(10.0) == ve.ca.ys[-1]                                # end value held
    # damping used negative whatever the sign in the file; fin-cant moment x4
    assert ve.clp(1.0) == -0.03 and ve.cmq(1.0) == -7.0 and ve.cnr(1.0) == -7.0
    assert ve.fin_cant_factor == 4.0
    assert ve.cn_alpha(2.0) == 10.0
    # thrust: zero outside the table; nozzle exit area from the 100 mm diameter
    assert en.thrust(0.0) == 800.0 and en.thrust(-0.01) == 0.0 and en.thrust(24.2) == 0.0
    assert en.burn_time == pytest.approx(24.18)
    assert en.nozzle_exit_area == pytest.approx(math.pi * 0.1 ** 2 / 4)
    assert not en.throttleable
    # wind table: ellipsoid height, u east, v north
    assert cfg.wind.ned(10.0) == pytest.approx((0.70625, -1.73438, 0.0))
    # Time Step = output interval, Flight End Time = cap; no parachute enabled
    assert cfg.solver.output_interval == 0.1 and cfg.solver.end_time == 100.0
    assert cfg.recovery.canopies == ()


def test_paths_relative_to_the_naming_file(sample_copy, tmp_path, monkeypatch):
    path = sample_copy(SOLVER)
    monkeypatch.chdir(tmp_path)            # not the sample directory
    cfg = load_config(path)
    assert cfg.vehicle.ca(0.0) == pytest.approx(4.9)


def test_parachutes_and_constant_blocks(sample_copy):
    sample_copy('sample_sequence_of_event.json', 'Enable Parachute Open', True)
    sample_copy('sample_sequence_of_event.json', 'Parachute.Enable Forced Apogee Open', True)
    sample_copy('sample_sequence_of_event.json', 'Enable Secondary Parachute Open', True)
    sample_copy('sample_param_engine.json', 'Enable Thrust File', False)
    path = sample_copy('sample_param_rocket.json', 'Enable CA File', False)
    cfg = load_config(path)
    primary, secondary = cfg.recovery.canopies
    assert primary.triggers == ('apogee',)      # forced apogee open: Open Time ignored
    assert primary.cd_s == 0.3 and secondary.cd_s == 1.3 and secondary.mode == 'add'
    assert cfg.engine.thrust(5.0) == 5780.0 and cfg.engine.thrust(13.8) == 0.0
    assert cfg.engine.mass_flow(1.0) == 3.0
    assert cfg.vehicle.ca(1.0) == 0.4 and cfg.vehicle.ca_burnout(1.0) == 0.5


@pytest.mark.parametrize('name, key, value', [
    ('sample_sequence_of_event.json', 'Enable Stage Separation', True),   # no stage above
    ('sample_sequence_of_event.json', 'Enable Program Attitude', True),
    ('sample_param_rocket.json', 'Enable Program Attitude', True),
    (SOLVER, 'Number of Stage', 4),
    (SOLVER, 'Number of Stage', True),
])
def test_unsupported_enabled_features_rejected(sample_copy, name, key, value):
    path = sample_copy(name, key, value)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert name in msg and key in msg and repr(value) in msg, msg


@pytest.mark.parametrize('name, key, value, delete, expect', [
    ('sample_param_rocket.json', 'Diameter [mm]', None, True, 'Diameter [mm]'),
    ('sample_param_rocket.json', 'Mass.Inert [kg]', -5.0, False, '-5.0'),
    ('sample_param_rocket.json', ('Constant X-C.G.', 'Constant X-C.G. from BodyTail [mm]'),
     5000.0, False, 'x_cg'),
    ('sample_sequence_of_event.json', 'Rail Launcher.Length [m]', 80.0, False, '80.0'),
    ('sample_param_engine.json', 'Thrust File.Thrust at vacuum File Path', 'none.csv', False,
     'none.csv'),
    ('sample_config_list_stage1.json', 'Rocket Configuration File Path', 'x.json', False,
     'x.json'),
    ('sample_param_rocket.json', 'Enable CNa File', True, False, 'CNa.csv'),
])
def test_bad_values_name_file_and_key(sample_copy, name, key, value, delete, expect):
    path = sample_copy(name, key, value, delete)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    msg = str(info.value)
    assert name in msg and expect in msg, msg


def test_bad_csv_rows_name_the_csv_and_line(sample_copy):
    path = sample_copy(SOLVER)
    csv_path = sample_copy.dir / 'sample_CA.csv'
    lines = csv_path.read_text().splitlines()
    lines[5] = '0.14,oops'
    csv_path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert 'sample_CA.csv' in str(info.value) and 'line 6' in str(info.value)
    lines[5] = '0.01,0.3'                     # Mach going back: not monotonic
    csv_path.write_text('\n'.join(lines) + '\n')
    with pytest.raises(ConfigError, match=r'sample_CA.csv.*x\[4\]'):
        load_config(path)
