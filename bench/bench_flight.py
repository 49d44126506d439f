"""
Benchmark of the flight core: batch flight wall time and the fixed-1 ms stepping rate.

1. The whole ForRocket sample flight as ONE process, Python start-up included:
   ``python -m forrocket_ros.cli.batch <sample> --quiet`` spawned several times (min / median
   wall time), as given (the file's 100 s cap) and to the landing (``--end-time 1000``),
   with 0.1 s output (the file's Time Step); also with the CSV trajectory written.
2. ``Flight.advance_to(t + 0.001)`` followed by ``truth()`` (the node's and the sensors'
   pattern) in calls per second, during boost and during coast, for the bundled rocket and
   the sample.

Run: ``python bench/bench_flight.py`` (from the repository; ``make bench`` runs them all).
Targets: batch flight < ~0.2 s wall; stepping >= 10 000 calls/s.
"""
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
SAMPLE = REPO / 'test' / 'data' / 'forrocket-sample' / 'sample_config_solver.json'
RUNS = 7


def batch_wall(args):
    """Return the wall times [s] of RUNS runs of the batch command with args."""
    env = dict(os.environ)
    env['PYTHONPATH'] = str(REPO) + os.pathsep + env.get('PYTHONPATH', '')
    times = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.batch', *args, '--quiet'],
                       check=True, env=env, cwd=str(REPO))
        times.append(time.perf_counter() - t0)
    return times


def stepping_rate(config, t_start, t_end, dt=0.001):
    """Return calls/s of advance_to(t + dt); truth() from t_start to t_end [s]."""
    from forrocket_ros.core.flight import Flight
    flight = Flight(config, ignition_time=0.0)
    flight.advance_to(t_start)
    n = int(round((t_end - t_start) / dt))
    t = t_start
    t0 = time.perf_counter()
    for _ in range(n):
        t += dt
        flight.advance_to(t)
        flight.truth()
    wall = time.perf_counter() - t0
    return n / wall, flight.phase


def main():
    """Print the figures."""
    print(f'batch flight, {RUNS} runs each, wall time incl. Python start-up [s]:')
    empty = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-c', 'pass'], check=True)
        empty.append(time.perf_counter() - t0)
    print(f'  python -c pass (start-up alone):      min {min(empty):.3f}  median '
          f'{statistics.median(empty):.3f}')
    with tempfile.TemporaryDirectory() as tmp:
        cases = [
            ('sample as given (100 s cap)', [str(SAMPLE)]),
            ('sample to landing (--end-time 1000)', [str(SAMPLE), '--end-time', '1000']),
            ('sample to landing + CSV 0.1 s', [str(SAMPLE), '--end-time', '1000', '--csv',
                                               str(Path(tmp) / 't.csv')]),
            ('bundled rocket to landing', []),
        ]
        for label, args in cases:
            times = batch_wall(args)
            print(f'  {label:<37} min {min(times):.3f}  median {statistics.median(times):.3f}')
    from forrocket_ros.config.loader import load_config
    print('fixed 1 ms stepping, advance_to(t + 0.001) + truth() [calls/s]:')
    default = load_config(validate_sensors=False)
    sample = load_config(SAMPLE, validate_sensors=False)
    for label, cfg, a, b in (('bundled rocket, boost 0.5-5 s', default, 0.5, 5.0),
                             ('bundled rocket, coast 8-20 s', default, 8.0, 20.0),
                             ('sample, boost 1-12 s', sample, 1.0, 12.0),
                             ('sample, coast 20-40 s', sample, 20.0, 40.0)):
        rate, phase = stepping_rate(cfg, a, b)
        print(f'  {label:<32} {rate:9.0f}  (phase at the end: {phase})')


if __name__ == '__main__':
    main()
