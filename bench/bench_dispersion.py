"""
Benchmark of dispersion campaigns: flights per second per worker, and 1 vs 2 workers.

1. One run in this process (``campaign.runner.run_one``, pad to landing, no trajectory
   output; beside it the ``flight`` command's own loop ``cli.batch.fly``): the bundled
   rocket and the ForRocket sample (its 100 s cap lifted to 1000 s), bare (canopies on
   their own triggers) and, for the bundled rocket, with the example avionics in the loop
   (barometer 50 Hz). CPU seconds per flight (the process's own time: less sensitive to
   other load) and wall seconds, minimum and median of ``--repeat``.
2. A Monte Carlo campaign of ``--runs`` bundled-rocket flights on a ``distributed``
   LocalCluster of 1 and of 2 worker processes (cluster started before the clock), wall
   time from the first submit to the last row: flights/s and flights/s per worker.

    .venv/bin/python bench/bench_dispersion.py [--repeat N] [--runs N] [--profile]

``--profile`` prints the top functions of one bare bundled flight. The machine has 2 cores
shared with other work: the load average is printed beside the figures.
"""
import argparse
import dataclasses
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from forrocket_ros.campaign import inputs, spec as campaign_spec  # noqa: E402
from forrocket_ros.campaign.execute import execute  # noqa: E402
from forrocket_ros.campaign.runner import run_one  # noqa: E402
from forrocket_ros.config.loader import load_config  # noqa: E402

SAMPLE = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', 'test', 'data',
                      'forrocket-sample', 'sample_config_solver.json')
MC = {'kind': 'monte_carlo', 'runs': 10, 'seed': 1,
      'monte_carlo': {'thrust_scale': {'normal': [1.0, 0.02]},
                      'wind_speed': {'uniform': [0.0, 6.0]},
                      'wind_direction_deg': {'uniform': [0.0, 360.0]}}}


def load():
    """Return (bundled, sample with the cap at 1000 s) configs."""
    bundled = load_config(None)
    sample = load_config(SAMPLE)
    sample = dataclasses.replace(sample, solver=dataclasses.replace(sample.solver,
                                                                    end_time=1000.0))
    return bundled, sample


def per_flight(config, spec, repeat):
    """Return (cpu list, wall list, row) of ``repeat`` runs of sample 0."""
    cpu, wall = [], []
    row = None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        row = run_one(config, spec, inputs.draw(spec, 0))
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    assert row['status'] == 'ok', row['error']
    return cpu, wall, row


def campaign_rate(config, spec, workers):
    """Return (wall [s], flights) of spec's runs on a LocalCluster of ``workers``."""
    import logging
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        client.submit(sum, [1]).result()          # workers up and answering
        rows = []
        t0 = time.perf_counter()
        execute(config, spec, range(spec.total_runs), rows.append, client=client)
        wall = time.perf_counter() - t0
    bad = [r for r in rows if r['status'] != 'ok']
    assert not bad, bad[0]['error']
    return wall, len(rows)


def main():
    """Print the figures."""
    p = argparse.ArgumentParser()
    p.add_argument('--repeat', type=int, default=5)
    p.add_argument('--runs', type=int, default=16)
    p.add_argument('--profile', action='store_true')
    args = p.parse_args()
    bundled, sample = load()
    bare = campaign_spec.from_mapping(dict(MC, runs=1), 'bench')
    avionics = campaign_spec.from_mapping(dict(MC, runs=1, avionics={'logic': 'example'}),
                                          'bench')
    print(f'load average {os.getloadavg()[0]:.2f} (2 cores)')
    print(f'one run in process, {args.repeat} repeats [s per flight]: cpu min / median, '
          'wall min / median')
    from forrocket_ros.cli.batch import fly
    for label, cfg in (('bundled rocket, `flight` loop', bundled),
                       ('ForRocket sample, `flight` loop', sample)):
        cpu, wall = [], []
        for _ in range(args.repeat):
            w0, c0 = time.perf_counter(), time.process_time()
            fly(cfg)
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - w0)
        print(f'  {label:<34} cpu {min(cpu):.3f} / {statistics.median(cpu):.3f}  wall '
              f'{min(wall):.3f} / {statistics.median(wall):.3f}  (the baseline: samples '
              'every 0.1 s to landing)')
    for label, cfg, spec in (('bundled rocket, bare', bundled, bare),
                             ('ForRocket sample, bare', sample, bare),
                             ('bundled rocket, example avionics', bundled, avionics)):
        cpu, wall, row = per_flight(cfg, spec, args.repeat)
        print(f'  {label:<34} cpu {min(cpu):.3f} / {statistics.median(cpu):.3f}  wall '
              f'{min(wall):.3f} / {statistics.median(wall):.3f}  '
              f'({1.0 / min(cpu):.1f} flights/s/core; landing at '
              f't = {row["vehicle_landing_time"]:.1f} s)')
    if args.profile:
        import cProfile
        import pstats
        pr = cProfile.Profile()
        pr.enable()
        run_one(bundled, bare, inputs.draw(bare, 0))
        pr.disable()
        pstats.Stats(pr).sort_stats('tottime').print_stats(15)
    spec = campaign_spec.from_mapping(dict(MC, runs=args.runs), 'bench')
    print(f'campaign of {args.runs} bundled-rocket flights on a LocalCluster '
          f'(load average {os.getloadavg()[0]:.2f}):')
    rates = {}
    for workers in (1, 2):
        wall, n = campaign_rate(bundled, spec, workers)
        rates[workers] = n / wall
        print(f'  {workers} worker(s): {wall:.2f} s wall, {n / wall:.2f} flights/s, '
              f'{n / wall / workers:.2f} flights/s per worker')
    print(f'  speed-up 1 -> 2 workers: {rates[2] / rates[1]:.2f}x')


if __name__ == '__main__':
    main()
