"""
The project's YAML configuration: the bundled rocket, units, and every bad input a ConfigError.

Bad inputs are table-driven: each case changes one key of the bundled rocket and the error
message must name the key and the offending value (and the file).
"""
import copy
import math
from pathlib import Path

from forrocket_ros.config.loader import default_config_path, load_config
from forrocket_ros.config.yaml_reader import config_from_mapping
from forrocket_ros.errors import ConfigError
import pytest
import yaml

DEFAULT = Path(default_config_path())
BASE = yaml.safe_load(DEFAULT.read_text())


def changed(**changes):
    """
    Return the bundled rocket's mapping with the given keys replaced (None deletes them).

    Keys are paths with '__' between the levels.
    """
    data = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        node = data
        keys = dotted.split('__')
        for k in keys[:-1]:
            node = node.setdefault(k, {}) if isinstance(node, dict) else node[int(k)]
        if value is None:
            node.pop(keys[-1])
        else:
            node[keys[-1]] = value
    return data


def test_default_rocket_loads_with_units_converted():
    cfg = load_config()
    assert cfg.source == str(DEFAULT)
    la = cfg.launch
    assert la.latitude == pytest.approx(math.radians(40.242865))
    assert la.elevation == pytest.approx(math.radians(85.0))
    assert la.ignition_time is None                      # waits for the launch command
    assert la.ground_height == 20.0 and la.height == 21.5
    ve = cfg.vehicle
    assert ve.reference_area == pytest.approx(math.pi * 0.157 ** 2 / 4)
    assert ve.x_cg.kind == 'propellant' and ve.x_cg.value(0.0, 0.5) == pytest.approx(1.555)
    assert ve.cnr.ys == ve.cmq.ys
    assert ve.fin_cant == pytest.approx(math.radians(0.1)) and ve.fin_cant_factor == 1.0
    en = cfg.engine
    assert en.nozzle_exit_area == pytest.approx(math.pi * 0.05 ** 2 / 4)
    # mass flow proportional to thrust, burning exactly the propellant (1e-12 relative)
    assert en.mass_flow.integral(0.0, en.burn_time) == pytest.approx(7.0, rel=1e-12)
    assert en.thrust(-0.1) == 0.0 and en.thrust(6.0) == 0.0
    assert [c.name for c in cfg.recovery.canopies] == ['drogue', 'main']
    main = cfg.recovery.canopies[1]
    assert main.triggers == ('altitude',) and main.altitude == 300.0 and main.mode == 'add'
    assert cfg.wind.speed(25.0) == pytest.approx(3.0 * (5.0 / 5.0) ** (1 / 6))
    assert cfg.sensors.imu.rate == 1000.0


def test_csv_files_relative_to_the_yaml(tmp_path):
    (tmp_path / 'motor.csv').write_text('time,thrust\n0,100\n1,200\n2,0\n')
    (tmp_path / 'aero.csv').write_text(
        'mach,ca,ca_bo,cna,xcp\n0,0.4,0.5,10,1.0\n2,0.5,0.6,9,1.1\n')
    (tmp_path / 'wind.csv').write_text('h,u,v\n0,1,2\n1000,3,4\n')
    data = changed(engine__thrust_curve=None, engine__thrust_file='motor.csv',
                   vehicle__aero={'file': 'aero.csv', 'cmq': -2.0},
                   wind={'model': 'table', 'file': 'wind.csv'})
    path = tmp_path / 'rocket.yaml'
    path.write_text(yaml.safe_dump(data))
    cfg = load_config(path)
    assert cfg.engine.thrust(0.5) == pytest.approx(150.0)
    assert cfg.engine.mass_flow.integral(0, 2) == pytest.approx(7.0)     # proportional
    assert cfg.vehicle.ca_burnout(1.0) == pytest.approx(0.55)
    assert cfg.vehicle.x_cp(2.5) == pytest.approx(1.1)                   # end value held
    assert cfg.wind.ned(500.0) == pytest.approx((3.0, 2.0, 0.0))


BAD = [
    # (changes, key in the message, value in the message)
    ({'vehicle__diameter': None}, 'vehicle.diameter', 'missing'),
    ({'vehicle__diameter': 'wide'}, 'vehicle.diameter', "'wide'"),
    ({'vehicle__length': float('nan')}, 'vehicle.length', 'nan'),
    ({'vehicle__mass__inert': -3.0}, 'vehicle.mass.inert', '-3.0'),
    ({'vehicle__mass__propellant': -1.0}, 'vehicle.mass.propellant', '-1.0'),
    ({'vehicle__aero__mach': [0.0, 0.3, 0.6, 0.5, 0.9, 1.0, 1.1, 1.2, 1.5, 2.0, 3.0]},
     'vehicle.aero.ca.x[3]', '0.5'),
    ({'vehicle__aero__ca': [0.4, 0.5]}, 'vehicle.aero.ca', '(11, 2)'),
    ({'vehicle__aero__cmq': 2.0}, 'vehicle.aero.cmq', '2.0'),
    ({'vehicle__x_cg': 5.0}, 'vehicle.x_cg', '5.0'),
    ({'vehicle__x_cg': {'full': 1.4, 'empty': -0.2}}, 'vehicle.x_cg', '-0.2'),
    ({'vehicle__inertia__pitch': {'full': 22.0, 'empty': 0.0}}, 'vehicle.inertia_pitch', '0.0'),
    ({'vehicle__colour': 'red'}, 'vehicle.colour', "'red'"),
    ({'launch__rail_length': 60.0}, 'launch.rail_length', '60.0'),
    ({'launch__elevation_deg': 0.0}, 'launch.elevation_deg', '0.0'),
    ({'launch__latitude_deg': 91.0}, 'launch.latitude_deg', '91.0'),
    ({'launch__ignition_time': -1.0}, 'launch.ignition_time', '-1.0'),
    ({'launch__ground_height': 30.0}, 'launch.ground_height', '30.0'),
    ({'engine__thrust_curve__thrust': [0, 2700, -5, 3300, 3150, 3100, 3000, 2850, 2700,
                                       2450, 1750, 600, 0]}, 'engine.thrust', '-5.0'),
    ({'engine__thrust_curve__time': [0.0, 0.05]}, 'engine.thrust_curve.thrust', '(2, 13)'),
    ({'engine__thrust_file': 'missing.csv'}, 'engine.thrust_file', "'missing.csv'"),
    ({'engine__min_throttle': 1.5}, 'engine.min_throttle', '1.5'),
    ({'recovery__canopies': [{'name': 'd', 'cd_s': 1.0, 'trigger': 'sometimes'}]},
     'recovery.canopies[0].trigger', "'sometimes'"),
    ({'recovery__canopies': [{'name': 'd', 'cd_s': 1.0, 'trigger': 'altitude'}]},
     'recovery.canopies[0].altitude', 'None'),
    ({'recovery__canopies': [{'name': 'd', 'cd_s': 1.0}, {'name': 'd', 'cd_s': 2.0}]},
     'recovery.canopies[1].name', "'d'"),
    ({'recovery__canopies': [{'name': 'd', 'cd_s': -1.0}]}, 'recovery.canopies[0].cd_s',
     '-1.0'),
    ({'recovery__canopies': [{'name': 'd', 'cd_s': 1.0, 'mode': 'swap'}]},
     'recovery.canopies[0].mode', "'swap'"),
    ({'wind__model': 'hurricane'}, 'wind.model', "'hurricane'"),
    ({'wind__speed': -2.0}, 'wind.speed', '-2.0'),
    ({'solver__rtol': 0.0}, 'solver.rtol', '0.0'),
    ({'solver__gravity': 'flat'}, 'solver.gravity', "'flat'"),
    ({'sensors': 'none'}, 'sensors', "'none'"),
]


@pytest.mark.parametrize('changes, key, value', BAD, ids=[b[1] for b in BAD])
def test_bad_input_is_a_config_error_naming_key_and_value(changes, key, value):
    with pytest.raises(ConfigError) as info:
        config_from_mapping(changed(**changes), 'rocket.yaml', DEFAULT.parent)
    msg = str(info.value)
    assert msg.startswith('rocket.yaml: ')
    assert key in msg and value in msg, msg


def test_bad_sensor_key_fails_at_load(tmp_path):
    path = tmp_path / 'r.yaml'
    path.write_text(yaml.safe_dump(changed(sensors={'imu': {'rat': 5}})))
    with pytest.raises(ConfigError, match='sensors.imu.rat'):
        load_config(path)
    # the batch path defers the sensors (no sensor import), then fails on first use
    cfg = load_config(path, validate_sensors=False)
    with pytest.raises(ConfigError):
        cfg.sensors


@pytest.mark.parametrize('text, words', [
    ('launch: [1, 2\n', 'not valid YAML'),
    ('- just a list\n', 'expected a mapping'),
])
def test_bad_yaml_files(tmp_path, text, words):
    path = tmp_path / 'r.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=words):
        load_config(path)


def test_missing_and_unknown_files(tmp_path):
    with pytest.raises(ConfigError, match='no such file'):
        load_config(tmp_path / 'nope.yaml')
    other = tmp_path / 'r.toml'
    other.write_text('x = 1\n')
    with pytest.raises(ConfigError, match='unknown file type'):
        load_config(other)


def test_config_is_frozen():
    cfg = load_config(validate_sensors=False)
    with pytest.raises(AttributeError):
        cfg.vehicle.length = 1.0


@pytest.mark.parametrize('pitch', [30.0, {'full': 22.0, 'empty': 19.0}])
def test_yaw_inertia_defaults_to_pitch(pitch):
    """An axisymmetric rocket may give pitch only; yaw then equals it in every form."""
    cfg = config_from_mapping(changed(vehicle__inertia__yaw=None,
                                      vehicle__inertia__pitch=pitch), 'yaw-less.yaml')
    assert cfg.vehicle.inertia_yaw == cfg.vehicle.inertia_pitch
