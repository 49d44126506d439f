"""
Benchmark of the fault layer's cost in the simulation loop (``simulation.Simulation``).

The bundled rocket with the default sensor rates (IMU 1 kHz, baro 50 Hz, GNSS 10 Hz, mag
100 Hz), ignition at t = 0, the first ``--seconds`` of flight stepped like the node's fast
mode, three ways: no fault plan; a plan whose faults never start (a command trigger: the
runner's per-step check only); and every IMU sample rewritten all the way (accel noise and
gyro bias active from t = 0, plus a stuck barometer). Prints CPU seconds per simulated
second and the real-time factor of each (best of ``--repeat``), and the overheads.

    .venv/bin/python bench/bench_faults.py [--seconds 20] [--repeat 3]
"""
import argparse
import dataclasses
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from forrocket_ros.config.faults import fault_plan_from_mapping  # noqa: E402
from forrocket_ros.config.loader import load_config  # noqa: E402
from forrocket_ros.simulation.loop import Simulation  # noqa: E402

PLANS = {
    'no plan': [],
    'armed, idle': [{'target': 'baro', 'kind': 'off', 'trigger': 'command'}],
    'IMU rewritten': [{'target': 'accel', 'kind': 'noise', 'sigma': 0.05},
                      {'target': 'gyro', 'kind': 'bias', 'value': [1e-3, 0.0, 0.0]},
                      {'target': 'baro', 'kind': 'stuck'}],
}


def run(config, seconds):
    sim = Simulation(config, seed=1, ignition_time=0.0)
    t0 = time.process_time()
    n = 0
    while sim.t < seconds:
        n += len(sim.advance_to(sim.next_time()))
    return time.process_time() - t0, n


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    p.add_argument('--seconds', type=float, default=20.0)
    p.add_argument('--repeat', type=int, default=3)
    args = p.parse_args(argv)
    base = load_config(None)
    best = {}
    for name, entries in PLANS.items():
        cfg = dataclasses.replace(base, faults=fault_plan_from_mapping(entries, 'bench'))
        best[name] = min(run(cfg, args.seconds) for _ in range(args.repeat))
    ref = best['no plan'][0]
    print(f'{args.seconds:g} s of flight, best of {args.repeat}, load {os.getloadavg()[0]:.2f}')
    for name, (cpu, n) in best.items():
        print(f'  {name:<14} {cpu / args.seconds * 1e3:7.1f} ms CPU per simulated s  '
              f'x{args.seconds / cpu:6.1f} real time  {n} outputs  '
              f'{(cpu / ref - 1.0) * 100.0:+5.1f} %')


if __name__ == '__main__':
    main()
