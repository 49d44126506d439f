"""
Dispersion campaigns: real Dask clusters, statistics against numpy, flights against ``flight``.

The campaigns fly a small rocket (a 2 s motor to about 1.2 km, barometer at 20 Hz, IMU off)
so that tens of runs take seconds; the zero-dispersion check flies the bundled rocket.
"""
import copy
import csv
import json
import math
import os
from pathlib import Path
import signal
import socket
import subprocess
import sys
import time

from forrocket_ros.campaign import inputs, spec as campaign_spec, stats
from forrocket_ros.campaign.output import offset_to_llh
import numpy
import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent
SAMPLE_DIR = REPO / 'test' / 'data' / 'forrocket-sample'
BIN = Path(sys.executable).parent
ENV = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get('PYTHONPATH', ''))


def small_rocket(tmp_path, dispersion, name='small.yaml', **sensors):
    """Write the small test rocket with ``dispersion`` as its campaign; return the path."""
    d = yaml.safe_load((REPO / 'config' / 'default_rocket.yaml').read_text())
    d['engine']['thrust_curve'] = {'time': [0.0, 0.05, 1.8, 2.0],
                                   'thrust': [0.0, 2500.0, 2300.0, 0.0]}
    d['vehicle']['mass']['propellant'] = 2.0
    d['vehicle']['x_cg'] = {'full': 1.60, 'empty': 1.70}
    d['recovery']['canopies'][0]['cd_s'] = 1.5
    d['recovery']['canopies'][1]['altitude'] = 150.0
    d['recovery']['canopies'][1]['cd_s'] = 12.0
    d['sensors'] = {'imu': {'enabled': False}, 'gnss': {'enabled': False},
                    'mag': {'enabled': False}, 'baro': dict({'rate': 20.0}, **sensors)}
    d['dispersion'] = dispersion
    path = tmp_path / name
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


MONTE_CARLO = {
    'kind': 'monte_carlo', 'runs': 4, 'seed': 7, 'recovery': ['parachute', 'ballistic'],
    'monte_carlo': {
        'thrust_scale': {'normal': [1.0, 0.03]},
        'inert_mass': {'uniform': [-0.5, 0.5]},
        'rail_elevation_deg': {'normal': [0.0, 1.0]},
        'wind_speed': {'uniform': [0.0, 6.0]},
        'wind_direction_deg': {'table': [0.0, 90.0, 180.0, 270.0]},
        'parachutes': {'drogue': {'cd_s_scale': {'normal': [1.0, 0.05]}}}},
    'avionics': {'logic': 'example', 'options': {'main_altitude': 150.0},
                 'apogee_window': 2.0, 'main_band': [100.0, 200.0]},
}


def dispersion(*args, check=True, timeout=200):
    """Run the dispersion command (a real process); return the CompletedProcess."""
    p = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.dispersion', *map(str, args)],
                       capture_output=True, text=True, env=ENV, cwd=str(REPO), timeout=timeout)
    if check:
        assert p.returncode == 0, p.stderr[-3000:]
    return p


def rows_of(out):
    """Return runs.csv's rows (raw text cells) sorted by run index."""
    with open(Path(out) / 'runs.csv', encoding='utf-8', newline='') as f:
        rows = list(csv.DictReader(f))
    return sorted(rows, key=lambda r: int(r['index']))


def free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


# ------------------------------------------------------------------ statistics vs numpy

def test_ellipse_and_percentiles_against_numpy():
    rng = numpy.random.default_rng(3)
    cov = numpy.array([[400.0 ** 2, 0.6 * 400 * 150], [0.6 * 400 * 150, 150.0 ** 2]])
    pts = rng.multivariate_normal([1200.0, -300.0], cov, size=20000)
    ell = stats.ellipse([tuple(p) for p in pts])
    # against numpy: mean, covariance (n - 1), eigen-decomposition; rounding only
    assert ell['center_east'] == pytest.approx(pts[:, 0].mean(), rel=1e-12)
    assert ell['center_north'] == pytest.approx(pts[:, 1].mean(), rel=1e-12)
    npcov = numpy.cov(pts.T)
    assert numpy.allclose(ell['covariance'], npcov, rtol=1e-10)
    w, v = numpy.linalg.eigh(npcov)
    assert ell['1sigma']['semi_major'] == pytest.approx(math.sqrt(w[1]), rel=1e-9)
    assert ell['1sigma']['semi_minor'] == pytest.approx(math.sqrt(w[0]), rel=1e-9)
    assert ell['3sigma']['semi_major'] == pytest.approx(3 * math.sqrt(w[1]), rel=1e-9)
    az = math.degrees(math.atan2(v[0, 1], v[1, 1])) % 180.0       # (east, north) major axis
    assert ell['azimuth_deg'] == pytest.approx(az, abs=1e-6)
    # contents against the 2-D normal law 1 - exp(-k^2/2): 4 binomial sigmas of 20000 points
    for k in (1, 2, 3):
        p = 1.0 - math.exp(-k * k / 2.0)
        assert abs(ell[f'{k}sigma']['inside'] - p) < 4 * math.sqrt(p * (1 - p) / len(pts))
    # the outline lies on the ellipse: Mahalanobis distance k
    inv = numpy.linalg.inv(npcov)
    for e, n in stats.ellipse_outline(ell, 2, n=16):
        d = numpy.array([e - ell['center_east'], n - ell['center_north']])
        assert math.sqrt(d @ inv @ d) == pytest.approx(2.0, rel=1e-9)
    xs = rng.normal(size=501).tolist()
    desc = stats.describe(xs)
    for q in (1, 5, 50, 95, 99):
        assert desc[f'p{q}'] == pytest.approx(numpy.percentile(xs, q), rel=1e-12, abs=1e-15)
    assert desc['std'] == pytest.approx(numpy.std(xs, ddof=1), rel=1e-12)


def test_axis_aligned_and_degenerate_ellipses():
    ell = stats.ellipse([(0.0, -3.0), (0.0, -1.0), (0.0, 1.0), (0.0, 3.0)])   # sigma 2.58 m
    assert ell['azimuth_deg'] == pytest.approx(0.0) and ell['1sigma']['semi_minor'] == 0.0
    assert ell['1sigma']['inside'] == 0.5 and ell['2sigma']['inside'] == 1.0
    ell = stats.ellipse([(-5.0, 0.0), (5.0, 0.0), (1.0, 0.0)])
    assert ell['azimuth_deg'] == pytest.approx(90.0)
    assert stats.ellipse([])['count'] == 0


def test_offset_to_llh_against_pymap3d():
    """The KML's east/north -> lat/lon inverse, checked with pymap3d's geodetic2enu."""
    pymap3d = pytest.importorskip('pymap3d')
    for east, north in ((3000.0, -4000.0), (-25000.0, 12000.0), (0.0, 0.0)):
        lat, lon = offset_to_llh(40.24, 140.01, east, north, 20.0)
        e, n, u = pymap3d.geodetic2enu(lat, lon, 20.0, 40.24, 140.01, 20.0)
        # same projection on the pad's axes: rounding of the iterations only (1 mm)
        assert (e, n) == (pytest.approx(east, abs=1e-3), pytest.approx(north, abs=1e-3))


# ------------------------------------------------------------------ the campaign definition

def test_forrocket_area_file_drives_the_grid():
    spec = campaign_spec.from_forrocket_area(SAMPLE_DIR / 'sample_config_area.json')
    assert spec.speeds == tuple(float(v) for v in range(1, 9))
    assert spec.directions_deg == (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)
    assert (spec.exponent, spec.reference_height) == (6.0, 5.0)
    assert spec.recovery == ('parachute', 'ballistic') and spec.total_runs == 128
    run = inputs.draw(spec, 2 * 8 * 2 + 3 * 2 + 1)          # speed 3, direction 135, ballistic
    assert (run.values, run.recovery) == ({'wind_speed': 3.0, 'wind_direction_deg': 135.0},
                                          'ballistic')


@pytest.mark.parametrize('bad, key', [
    ({'kind': 'grid'}, 'dispersion.kind'),
    ({'kind': 'monte_carlo', 'monte_carlo': {'thrust_scale': {'normal': [1.0, -1.0]}}},
     'dispersion.monte_carlo.thrust_scale.normal'),
    ({'kind': 'monte_carlo', 'monte_carlo': {'thrust_scal': 1.0}},
     'dispersion.monte_carlo.thrust_scal'),
    ({'kind': 'monte_carlo', 'runs': 0, 'monte_carlo': {}}, 'dispersion.runs'),
    ({'kind': 'wind_grid', 'wind_grid': {'speeds': [-1.0], 'directions_deg': [0.0]}},
     'dispersion.wind_grid.speeds'),
    ({'kind': 'monte_carlo', 'monte_carlo': {}, 'faults': {'baro': 'stuck'}},
     'dispersion.faults'),
    ({'kind': 'monte_carlo', 'monte_carlo': {},
      'faults': [{'target': 'recovery', 'canopy': 'drogue', 'kind': 'explode'}]},
     'dispersion.faults[0].kind'),
    ({'kind': 'monte_carlo', 'monte_carlo': {},
      'faults': [{'id': 'a', 'target': 'baro', 'kind': 'stuck'},
                 {'target': 'recovery', 'canopy': 'drogue', 'kind': 'fail',
                  'probability': 1.5}]},
     'dispersion.faults[1].probability'),
])
def test_bad_campaign_names_the_key(bad, key):
    from forrocket_ros.errors import ConfigError
    with pytest.raises(ConfigError) as exc:
        campaign_spec.from_mapping(bad, 'x.yaml')
    assert exc.value.key == key


def test_samples_depend_on_seed_and_sample_only():
    spec = campaign_spec.from_mapping(MONTE_CARLO, 'x.yaml')
    a = [inputs.draw(spec, i) for i in range(spec.total_runs)]
    b = [inputs.draw(spec, i) for i in reversed(range(spec.total_runs))][::-1]
    assert a == b
    assert a[0].values == a[1].values and a[0].seed == a[1].seed          # both modes
    assert a[0].values != a[2].values
    other = campaign_spec.from_mapping(dict(MONTE_CARLO, seed=8), 'x.yaml')
    assert inputs.draw(other, 0).values != a[0].values


# ------------------------------------------------------------------ flights vs `flight`

def test_zero_dispersion_wind_grid_reproduces_flight(tmp_path):
    """Each grid point == `flight` of the same rocket with that wind written in its file."""
    base = yaml.safe_load((REPO / 'config' / 'default_rocket.yaml').read_text())
    grid = {'kind': 'wind_grid', 'reference_height': 5.0, 'exponent': 6.0,
            'wind_grid': {'speeds': [3.0, 7.0], 'directions_deg': [45.0]}}
    rocket = tmp_path / 'rocket.yaml'
    rocket.write_text(yaml.safe_dump(dict(base, dispersion=grid), sort_keys=False))
    dispersion(rocket, '--out', tmp_path / 'out', '--workers', 0, '--quiet')
    rows = rows_of(tmp_path / 'out')
    assert len(rows) == 2
    for row in rows:
        one = copy.deepcopy(base)
        one['wind'] = {'model': 'power_law', 'speed': float(row['wind_speed']),
                       'reference_height': 5.0, 'exponent': 6.0,
                       'direction_from_deg': float(row['wind_direction_deg'])}
        path = tmp_path / f'one{row["index"]}.yaml'
        path.write_text(yaml.safe_dump(one, sort_keys=False))
        js = tmp_path / f'one{row["index"]}.json'
        p = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.batch', str(path),
                            '--json', str(js), '--quiet'], env=ENV, capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        s = json.loads(js.read_text())
        # the same model, steps and sampling: equal to the last bit (repr round trip)
        assert float(row['apogee_height_agl']) == s['apogee']['height_agl']
        assert float(row['apogee_time']) == s['apogee']['time']
        assert float(row['max_mach']) == s['max_mach']['value']
        assert float(row['vehicle_landing_time']) == s['landing']['time']
        assert float(row['vehicle_landing_speed']) == s['landing']['speed']
        assert float(row['vehicle_landing_lat_deg']) == s['landing']['lat_deg']
        assert float(row['vehicle_landing_lon_deg']) == s['landing']['lon_deg']
        assert float(row['vehicle_landing_east']) == s['landing']['east']
        assert float(row['vehicle_landing_north']) == s['landing']['north']
        main = next(p for p in s['parachutes'] if p['canopy'] == 'main'
                    and p['event'] == 'deploy')
        assert float(row['main_deploy_height_agl']) == main['height_agl']
    # the two grid points differ where the wind matters
    assert rows[0]['vehicle_landing_east'] != rows[1]['vehicle_landing_east']


# ------------------------------------------------------------------ real Dask clusters

def test_local_cluster_and_separate_scheduler_give_identical_rows(tmp_path):
    rocket = small_rocket(tmp_path, MONTE_CARLO)
    dispersion(rocket, '--out', tmp_path / 'local', '--workers', 2, '--quiet')
    port = free_port()
    address = f'tcp://127.0.0.1:{port}'
    procs = [subprocess.Popen([str(BIN / 'dask'), 'scheduler', '--host', '127.0.0.1',
                               '--port', str(port), '--no-dashboard'], env=ENV,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen(
            [str(BIN / 'dask'), 'worker', address, '--host', '127.0.0.1', '--nworkers', '1',
             '--nthreads', '1', '--no-dashboard'], env=ENV, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL))
        dispersion(rocket, '--out', tmp_path / 'remote', '--scheduler', address, '--quiet')
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    # and the same runs in this process, without Dask, formatted as the CSV writes them
    from forrocket_ros.campaign.execute import execute
    from forrocket_ros.campaign.output import columns, format_value
    from forrocket_ros.campaign.runner import result_columns
    from forrocket_ros.cli.dispersion import load_campaign
    config, spec = load_campaign(rocket)
    cols = columns(spec, result_columns(config, spec))
    serial = []
    execute(config, spec, range(spec.total_runs), serial.append, workers=0)
    serial = [{c: format_value(r.get(c)) for c in cols}
              for r in sorted(serial, key=lambda r: r['index'])]
    local, remote = (rows_of(tmp_path / d) for d in ('local', 'remote'))
    assert len(local) == 8
    assert local == remote == serial
    assert all(r['status'] == 'ok' for r in local), [r['error'] for r in local]
    # the rows carry the sampled inputs and the avionics' decisions
    assert len({r['thrust_scale'] for r in local}) == 4
    assert all(r['avionics_drogue_on_time'] == 'true' for r in local
               if r['recovery'] == 'parachute')
    s = json.loads((tmp_path / 'local' / 'summary.json').read_text())
    assert set(s['landing_ellipses']['vehicle']) == {'parachute', 'ballistic'}
    kml = (tmp_path / 'local' / 'landing.kml').read_text()
    assert kml.count('<Point>') == 8 + 1 and kml.count('<LineString>') == 6
    for png in ('landing_map.png', 'apogee_histogram.png'):
        assert (tmp_path / 'local' / png).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


# ------------------------------------------------------------------ faults and interrupts

def test_failing_run_is_recorded_and_the_campaign_goes_on(tmp_path):
    camp = {'kind': 'monte_carlo', 'runs': 8, 'seed': 1,
            'monte_carlo': {'inert_mass': {'table': [0.0, -25.0]}}}     # -25 kg: no vehicle
    rocket = small_rocket(tmp_path, camp)
    dispersion(rocket, '--out', tmp_path / 'out', '--workers', 0, '--quiet')
    rows = rows_of(tmp_path / 'out')
    assert len(rows) == 8
    bad = [r for r in rows if float(r['inert_mass']) == -25.0]
    good = [r for r in rows if float(r['inert_mass']) == 0.0]
    assert bad and good
    assert all(r['status'] == 'error' and 'inert_mass' in r['error'] for r in bad)
    assert all(r['status'] == 'ok' and r['vehicle_landing_time'] for r in good)
    s = json.loads((tmp_path / 'out' / 'summary.json').read_text())
    assert s['status'] == {'ok': len(good), 'not_landed': 0, 'error': len(bad)}
    assert s['results']['apogee_height_agl']['parachute']['count'] == len(good)


def test_resume_after_sigint_completes_the_same_table(tmp_path):
    camp = dict(MONTE_CARLO, runs=10, recovery=['parachute'])
    rocket = small_rocket(tmp_path, camp)
    out = tmp_path / 'out'
    p = subprocess.Popen([sys.executable, '-m', 'forrocket_ros.cli.dispersion', str(rocket),
                          '--out', str(out), '--workers', '0', '--quiet'], env=ENV,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (out / 'runs.csv').exists() and \
                (out / 'runs.csv').read_text().count('\n') >= 1 + 3:
            break
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert 'resume' in err
    partial = rows_of(out)
    assert 3 <= len(partial) < 10
    again = dispersion(rocket, '--out', out, '--workers', 0, '--quiet', check=False)
    assert again.returncode == 2 and 'runs.csv exists' in again.stderr
    dispersion(rocket, '--out', out, '--workers', 0, '--resume', '--quiet')
    dispersion(rocket, '--out', tmp_path / 'whole', '--workers', 0, '--quiet')
    resumed = rows_of(out)
    assert [r['index'] for r in resumed] == [str(i) for i in range(10)]
    assert resumed == rows_of(tmp_path / 'whole')
    assert resumed[:len(partial)] == partial or all(r in resumed for r in partial)


# ------------------------------------------------------------------ avionics in the loop

def test_avionics_statistics_on_a_late_detector(tmp_path):
    """A detector confirming apogee over 60 samples at 20 Hz fires about 3 s late."""
    late = copy.deepcopy(MONTE_CARLO)
    late.update(runs=4, recovery=['parachute'])
    late['avionics'] = {'logic': 'example', 'apogee_window': 1.0, 'main_band': [300.0, 400.0],
                        'options': {'main_altitude': 150.0, 'descending_samples': 60}}
    rocket = small_rocket(tmp_path, late)
    dispersion(rocket, '--out', tmp_path / 'late', '--workers', 0, '--quiet')
    av = json.loads((tmp_path / 'late' / 'summary.json').read_text())['avionics']
    assert av['runs'] == 4 and av['drogue_fired_fraction'] == 1.0
    assert av['drogue_on_time_fraction'] == 0.0
    # 60 samples / 20 Hz = 3 s after the filtered speed turns negative (itself ~0.5 s late)
    assert 3.0 < av['apogee_delay']['mean'] < 4.5, av['apogee_delay']
    assert av['main_in_band_fraction'] == 0.0          # the main opens at ~150 m, not 300-400
    assert 140.0 < av['main_deploy_height_agl']['mean'] < 150.0
    rows = rows_of(tmp_path / 'late')
    for r in rows:
        assert float(r['drogue_deploy_time']) - float(r['apogee_time']) == \
            pytest.approx(float(r['avionics_apogee_delay']), abs=1e-12)
        # the canopies opened only on the avionics' commands: not at the true apogee
        assert float(r['drogue_deploy_time']) > float(r['apogee_time']) + 3.0


def test_user_avionics_class(tmp_path):
    """A user class (package.module:Class) drives the deployments: fires at 10 s, then done."""
    mod = tmp_path / 'my_avionics.py'
    mod.write_text(
        'class Timer:\n'
        '    sensors = ("baro",)\n'
        '    def __init__(self, canopies, at=10.0):\n'
        '        self.canopies, self.at, self.finished = canopies, at, False\n'
        '    def update(self, sample):\n'
        '        if not self.finished and sample.t >= self.at:\n'
        '            self.finished = True\n'
        '            return list(self.canopies)\n'
        '        return []\n')
    camp = {'kind': 'monte_carlo', 'runs': 2, 'monte_carlo': {'wind_speed': 2.0},
            'avionics': {'logic': 'my_avionics:Timer', 'options': {'at': 10.0}}}
    rocket = small_rocket(tmp_path, camp)
    env = dict(ENV, PYTHONPATH=str(tmp_path) + os.pathsep + ENV['PYTHONPATH'])
    p = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.dispersion', str(rocket),
                        '--out', str(tmp_path / 'out'), '--workers', '0', '--quiet'],
                       env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    for r in rows_of(tmp_path / 'out'):
        assert r['status'] == 'ok'
        assert float(r['drogue_deploy_time']) == pytest.approx(10.0)   # the 20 Hz sample
        assert float(r['main_deploy_time']) == pytest.approx(10.0)
    bad = small_rocket(tmp_path, dict(camp, avionics={'logic': 'my_avionics:Nope'}), 'b.yaml')
    p = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.dispersion', str(bad),
                        '--out', str(tmp_path / 'bad'), '--workers', '0'],
                       env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and 'dispersion.avionics' in p.stderr and 'Nope' in p.stderr


# ------------------------------------------------------------------ faults drawn per run

DROGUE_FAILS = {
    'kind': 'monte_carlo', 'runs': 20, 'seed': 11, 'recovery': ['parachute', 'ballistic'],
    'monte_carlo': {'wind_speed': {'uniform': [0.0, 4.0]},
                    'thrust_scale': {'normal': [1.0, 0.02]}},
    'avionics': {'logic': 'example', 'apogee_window': 2.0},
    'faults': [{'id': 'drogue_fails', 'target': 'recovery', 'canopy': 'drogue',
                'kind': 'fail', 'probability': 0.5}],
}


def drogue_only_rocket(tmp_path, camp, name='drogue.yaml'):
    """Return the small rocket without its main: a failed drogue means a ballistic fall."""
    path = small_rocket(tmp_path, camp, name)
    d = yaml.safe_load(path.read_text())
    d['recovery']['canopies'] = d['recovery']['canopies'][:1]
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    return path


def test_campaign_draws_a_drogue_failure_per_run(tmp_path):
    """20 samples x (parachute, ballistic), a drogue 'fail' at probability 0.5 per sample."""
    from forrocket_ros.cli import dispersion as dispersion_cli
    rocket = drogue_only_rocket(tmp_path, DROGUE_FAILS)
    dispersion(rocket, '--out', tmp_path / 'a', '--workers', 0, '--quiet')
    rows = rows_of(tmp_path / 'a')
    assert len(rows) == 40 and all(r['status'] == 'ok' for r in rows), \
        [r['error'] for r in rows if r['status'] != 'ok']
    # a sample's draw is shared by its two modes (the same run seed)
    for par, bal in zip(rows[0::2], rows[1::2]):
        assert (par['recovery'], bal['recovery']) == ('parachute', 'ballistic')
        assert par['seed'] == bal['seed'] and par['faults_drawn'] == bal['faults_drawn']
        assert par['faults_drawn'] in ('', 'drogue_fails')
    drew = [r for r in rows[0::2] if r['faults_drawn'] == 'drogue_fails']
    spared = [r for r in rows[0::2] if r['faults_drawn'] == '']
    # binomial(20, 0.5): mean 10, sigma 2.24; 3 sigma bound
    assert abs(len(drew) - 10) <= 3 * math.sqrt(20 * 0.25), len(drew)
    assert drew and spared
    # it fired where a drogue exists; in the ballistic mode it was refused (no canopy)
    assert all(r['faults_fired'] == 'drogue_fails' for r in drew)
    assert all(r['faults_fired'] == '' for r in rows[1::2])
    by_seed = {r['seed']: r for r in rows[1::2]}
    for r in drew:
        # the avionics commanded the drogue on time, the canopy never inflated: the run
        # lands as its ballistic twin (same sample) does, to 1e-4 (the deploy event only
        # splits the integration step: 2e-6 seen)
        assert r['avionics_drogue_on_time'] == 'true' and r['drogue_deploy_time']
        assert r['drogue_open_time'] == ''
        twin = float(by_seed[r['seed']]['vehicle_landing_speed'])
        assert float(r['vehicle_landing_speed']) == pytest.approx(twin, rel=1e-4)
    slow = max(float(r['vehicle_landing_speed']) for r in spared)
    fast = min(float(r['vehicle_landing_speed']) for r in drew)
    assert fast > 3.0 * slow, (fast, slow)
    s = json.loads((tmp_path / 'a' / 'summary.json').read_text())
    f = s['faults']['drogue_fails']
    assert f['drawn_runs'] == 2 * len(drew) and f['fired_runs'] == len(drew)
    assert f['drawn_fraction'] == pytest.approx(len(drew) / 20)
    w, wo = f['with']['parachute'], f['without']['parachute']
    assert (w['runs'], wo['runs']) == (len(drew), len(spared))
    assert w['drogue_on_time_fraction'] == 1.0 and wo['drogue_on_time_fraction'] == 1.0
    assert w['landing_speed_mean'] == pytest.approx(
        sum(float(r['vehicle_landing_speed']) for r in drew) / len(drew), rel=1e-12)
    assert w['landing_speed_mean'] > 3.0 * wo['landing_speed_mean']
    # the same seed again, in this process and a shorter campaign: the same rows, bit for bit
    assert dispersion_cli.main([str(rocket), '--out', str(tmp_path / 'b'), '--workers', '0',
                                '--runs', '6', '--quiet']) == 0
    assert rows_of(tmp_path / 'b') == rows[:12]


def test_bare_run_with_a_drawn_fault_equals_flight_with_that_plan(tmp_path):
    """Without avionics the run flies its drawn plan as ``flight`` (batch.fly) flies it."""
    from forrocket_ros.campaign.runner import run_one
    from forrocket_ros.cli import batch
    from forrocket_ros.cli.dispersion import load_campaign
    camp = {'kind': 'monte_carlo', 'runs': 2, 'seed': 3, 'recovery': ['parachute'],
            'monte_carlo': {'wind_speed': 2.0},
            'faults': [{'id': 'drogue_fails', 'target': 'recovery', 'canopy': 'drogue',
                        'kind': 'fail', 'trigger': {'time': 1.0}}]}
    config, spec = load_campaign(drogue_only_rocket(tmp_path, camp))
    for i in range(2):
        run = inputs.draw(spec, i)
        assert [f.id for f in run.faults.faults] == ['drogue_fails']
        row = run_one(config, spec, run)
        assert row['status'] == 'ok' and row['faults_fired'] == 'drogue_fails', row['error']
        cfg = inputs.apply(config, spec, run)
        s = batch.fly(cfg, faults=run.faults, seed=run.seed).summary
        # the same steps and fault times: equal to the last bit
        assert row['vehicle_landing_speed'] == s['landing']['speed']
        assert row['vehicle_landing_time'] == s['landing']['time']
        assert row['max_mach'] == s['max_mach']['value']
        assert row['vehicle_landing_speed'] > 100.0          # ballistic (drogue only: ~5x)


def test_campaign_fault_checked_against_the_vehicle(tmp_path):
    """An unknown canopy and an id already in the rocket file's faults: are refused."""
    from forrocket_ros.cli.dispersion import load_campaign
    from forrocket_ros.errors import ConfigError
    bad = dict(DROGUE_FAILS, faults=[{'target': 'recovery', 'canopy': 'reserve',
                                      'kind': 'fail'}])
    with pytest.raises(ConfigError) as exc:
        load_campaign(drogue_only_rocket(tmp_path, bad, 'bad.yaml'))
    assert exc.value.key == 'dispersion.faults[0].canopy' and exc.value.value == 'reserve'
    path = drogue_only_rocket(tmp_path, DROGUE_FAILS, 'twice.yaml')
    d = yaml.safe_load(path.read_text())
    d['faults'] = [{'id': 'drogue_fails', 'target': 'baro', 'kind': 'stuck'}]
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    with pytest.raises(ConfigError) as exc:
        load_campaign(path)
    assert exc.value.key == 'dispersion.faults[0].id'
    # distinct ids: the file's plan first, then the campaign's
    d['faults'][0]['id'] = 'baro_stuck'
    path.write_text(yaml.safe_dump(d, sort_keys=False))
    _, spec = load_campaign(path)
    assert [f.id for f in spec.faults.faults] == ['baro_stuck', 'drogue_fails']


# ------------------------------------------------------------------ flight --plot

def test_flight_plot_writes_pngs(tmp_path):
    p = subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.batch',
                        str(small_rocket(tmp_path, {'kind': 'monte_carlo', 'monte_carlo': {}})),
                        '--plot', str(tmp_path / 'plots'), '--quiet'],
                       env=ENV, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    names = sorted(x.name for x in (tmp_path / 'plots').iterdir())
    assert names == ['acceleration.png', 'altitude.png', 'angle_of_attack.png', 'attitude.png',
                     'dynamic_pressure.png', 'flight.png', 'speed.png']
    for n in names:
        data = (tmp_path / 'plots' / n).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10000


# ------------------------------------------------------------------ as ros2 run finds it

def test_installed_dispersion_executable(sim_install, ros_env, tmp_path):
    """The colcon-installed ``dispersion`` (what ``ros2 run forrocket_ros dispersion`` runs)."""
    from conftest import executable
    exe = executable(sim_install, 'dispersion')
    assert exe.is_file() and os.access(exe, os.X_OK)
    rocket = small_rocket(tmp_path, {'kind': 'wind_grid', 'wind_grid': {
        'speeds': [4.0], 'directions_deg': [0.0, 180.0]}})
    p = subprocess.run([str(exe), str(rocket), '--out', str(tmp_path / 'out'), '--workers', '0'],
                       env=ros_env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rows = rows_of(tmp_path / 'out')
    assert [r['status'] for r in rows] == ['ok', 'ok']
    # a north wind (from 0 deg) carries the vehicle south, a south wind north
    assert float(rows[0]['vehicle_landing_north']) < float(rows[1]['vehicle_landing_north'])
    assert 'Dispersion of' in p.stdout
