"""
Benchmark of a multi-stage flight: pad to every body's landing, as one process.

1. ``python -m forrocket_ros.cli.batch <config> --quiet`` spawned RUNS times (min / median wall
   time, Python start-up included) for the two-stage example ``config/two_stage_rocket.yaml``
   and the two-stage ForRocket test vehicle, against the single-stage bundled rocket;
2. the same flights in-process (``batch.fly``): wall time and integrator steps per body, and
   the cost per integrator step (a two-stage flight integrates two bodies after separation,
   so its cost is about the sum of two single-body flights of the same durations).

Run: ``python bench/bench_stages.py`` (from the repository).
"""
import os
from pathlib import Path
import statistics
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
RUNS = 5
CASES = (
    ('single stage: bundled rocket', REPO / 'config' / 'default_rocket.yaml'),
    ('two stages: config/two_stage_rocket.yaml', REPO / 'config' / 'two_stage_rocket.yaml'),
    ('two stages: ForRocket test vehicle',
     REPO / 'test' / 'data' / 'forrocket-two-stage' / 'two_stage_config_solver.json'),
)


def batch_wall(path):
    """Return the wall times [s] of RUNS runs of the batch command on path."""
    env = dict(os.environ)
    env['PYTHONPATH'] = str(REPO) + os.pathsep + env.get('PYTHONPATH', '')
    times = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-m', 'forrocket_ros.cli.batch', str(path), '--quiet'],
                       check=True, env=env, cwd=str(REPO))
        times.append(time.perf_counter() - t0)
    return times


def main():
    """Print the figures."""
    from forrocket_ros.cli import batch
    from forrocket_ros.config.loader import load_config
    print(f'batch flight to every landing, {RUNS} runs, wall incl. Python start-up [s]:')
    for label, path in CASES:
        t = batch_wall(path)
        print(f'  {label:<44} min {min(t):.3f}  median {statistics.median(t):.3f}')
    print('in-process batch.fly (best of 3): wall [s], integrator steps, wall per step (0.1 s '
          'output sampling included) [us]:')
    for label, path in CASES:
        cfg = load_config(path, validate_sensors=False)
        best = None
        for _ in range(3):
            t0 = time.perf_counter()
            res = batch.fly(cfg)
            wall = time.perf_counter() - t0
            best = wall if best is None else min(best, wall)
        s = res.summary
        entries = s['stages'] if 'stages' in s else [dict(s, stage='-')]
        steps = sum(e['integrator_steps'] for e in entries)
        per = ', '.join(f"{e['stage']} {e['integrator_steps']} steps to "
                        f"{e['end']['time']:.0f} s" for e in entries)
        print(f'  {label:<44} {best:.3f} s  {steps:5d} steps  {1e6 * best / steps:6.1f} us/step'
              f'  ({per})')


if __name__ == '__main__':
    main()
