"""
Review findings on input reading: inputs that used to escape as tracebacks or misread silently.

Each case is a realistic file a team could hand the simulator: a CSV or JSON saved in
Shift-JIS (ForRocket is a Japanese program; its users' headers and comments are Japanese), a
JSON or YAML with a byte-order mark, an integer too large for a float, a CSV row with an empty
cell in the middle (which used to shift the later columns left: thrust read as mass flow).
Each must either load exactly as the clean file does, or raise ConfigError naming the file,
the key (or CSV line) and the value.
"""
import copy
import json
from pathlib import Path

from conftest import copy_sample
from forrocket_ros.config.loader import load_config
from forrocket_ros.config.reading import read_csv
from forrocket_ros.config.yaml_reader import config_from_mapping
from forrocket_ros.core.tables import Table1D
from forrocket_ros.errors import ConfigError
import pytest
import yaml

SOLVER = 'sample_config_solver.json'
REPO = Path(__file__).resolve().parent.parent
DEFAULT_YAML = REPO / 'config' / 'default_rocket.yaml'


@pytest.fixture
def sample(tmp_path):
    """Return a writable copy of the ForRocket sample directory."""
    return copy_sample(tmp_path)


def _same_engine(a, b):
    return (a.engine.thrust.xs == b.engine.thrust.xs
            and a.engine.thrust.ys == b.engine.thrust.ys
            and a.engine.mass_flow.ys == b.engine.mass_flow.ys)


def test_shift_jis_csv_header_is_skipped_like_any_header(sample):
    """The reference program skips the first row whatever its bytes: so must we."""
    clean = load_config(sample / SOLVER)
    p = sample / 'sample_thrust.csv'
    body = p.read_bytes().split(b'\n', 1)[1]
    p.write_bytes('時間[s],推力[N],質量流量[kg/s]\n'.encode('shift_jis') + body)
    cfg = load_config(sample / SOLVER)
    assert _same_engine(cfg, clean)


def test_utf8_bom_csv_and_json_load(sample):
    clean = load_config(sample / SOLVER)
    for name in ('sample_thrust.csv', 'sample_param_engine.json', SOLVER):
        p = sample / name
        p.write_bytes(b'\xef\xbb\xbf' + p.read_bytes())
    cfg = load_config(sample / SOLVER)
    assert _same_engine(cfg, clean)
    assert cfg.launch == clean.launch


def test_non_utf8_bytes_in_a_csv_data_row_name_the_line(sample):
    p = sample / 'sample_thrust.csv'
    lines = p.read_bytes().split(b'\n')
    lines[3] = lines[3].rstrip(b'\r') + b',' + '秒'.encode('shift_jis') + b'\r'
    p.write_bytes(b'\n'.join(lines))
    with pytest.raises(ConfigError) as e:
        load_config(sample / SOLVER)
    assert e.value.source.endswith('sample_thrust.csv')
    assert e.value.key == 'line 4'


def test_shift_jis_json_loads_like_the_reference_program(sample):
    """Japanese text in a Shift-JIS JSON's values (a model ID, a comment) must not crash."""
    p = sample / 'sample_param_rocket.json'
    data = json.loads(p.read_text())
    data['Comment CA'] = '軸力係数'
    p.write_bytes(json.dumps(data, ensure_ascii=False).encode('shift_jis'))
    s = sample / SOLVER
    data = json.loads(s.read_text())
    data['Model ID'] = '観測ロケット'
    s.write_bytes(json.dumps(data, ensure_ascii=False).encode('shift_jis'))
    cfg = load_config(s)
    assert cfg.name == '観測ロケット'
    assert cfg.vehicle.diameter == pytest.approx(0.18)


def test_undecodable_json_is_a_config_error(sample):
    p = sample / 'sample_param_engine.json'
    # 0x81 0x22: neither UTF-8 nor Shift-JIS (a lead byte before an ASCII quote)
    p.write_bytes(b'{"Nozzle Exit Diameter [mm]": 100.0, "x": "\x81"}')
    with pytest.raises(ConfigError) as e:
        load_config(sample / SOLVER)
    assert e.value.source.endswith('sample_param_engine.json')
    assert e.value.key == '<file>'


def test_non_utf8_yaml_is_a_config_error(tmp_path):
    p = tmp_path / 'bad.yaml'
    p.write_bytes(DEFAULT_YAML.read_bytes() + '\n# 日本語\n'.encode('shift_jis'))
    with pytest.raises(ConfigError) as e:
        load_config(p)
    assert e.value.source == str(p)
    assert e.value.key == '<file>'


@pytest.mark.parametrize('row, reason', [
    (b'0.0806,,0.939497802', 'empty cell'),           # used to read thrust = 0.939 N
    (b',2458.398701,0.939497802', 'empty cell'),
], ids=['middle', 'first'])
def test_csv_empty_cell_in_a_row_is_an_error_not_a_shift(sample, row, reason):
    p = sample / 'sample_thrust.csv'
    text = p.read_bytes().replace(b'0.0806,2458.398701,0.939497802', row)
    p.write_bytes(text)
    with pytest.raises(ConfigError) as e:
        load_config(sample / SOLVER)
    assert e.value.source.endswith('sample_thrust.csv')
    assert e.value.key == 'line 3'
    assert reason in e.value.reason


def test_csv_trailing_empty_cells_still_accepted(tmp_path):
    """Spreadsheet exports end rows with commas: trailing empty cells are not data."""
    p = tmp_path / 't.csv'
    p.write_text('time,thrust,\n0,10,,\n1,20,\n')
    assert read_csv(p, 'x.yaml', 'engine.thrust_file', 2) == [[0.0, 10.0], [1.0, 20.0]]


def test_huge_integer_in_json_is_a_config_error(sample):
    p = sample / 'sample_param_rocket.json'
    p.write_text(p.read_text().replace('"Diameter [mm]": 180.0',
                                       '"Diameter [mm]": 1' + '0' * 400))
    with pytest.raises(ConfigError) as e:
        load_config(sample / SOLVER)
    assert e.value.key == 'Diameter [mm]'
    assert e.value.source.endswith('sample_param_rocket.json')


@pytest.mark.parametrize('path, value, key', [
    (('vehicle', 'diameter'), 10 ** 400, 'vehicle.diameter'),
    (('vehicle', 'aero', 'mach'), [0.0, 10 ** 400], 'vehicle.aero.mach[1]'),
], ids=['number', 'list'])
def test_huge_integer_in_yaml_is_a_config_error(path, value, key):
    data = copy.deepcopy(yaml.safe_load(DEFAULT_YAML.read_text()))
    node = data
    for k in path[:-1]:
        node = node[k]
    if path[-1] == 'mach' and 'mach' not in node:
        pytest.skip('bundled rocket has no mach list')
    node[path[-1]] = value
    with pytest.raises(ConfigError) as e:
        config_from_mapping(data, 'r.yaml', DEFAULT_YAML.parent)
    assert e.value.key == key


def test_table_with_huge_integer_is_a_config_error():
    with pytest.raises(ConfigError) as e:
        Table1D((0, 10 ** 400), (1.0, 2.0), 'hold', 'f.csv', 'k')
    assert e.value.key == 'k.x'
