"""
Benchmark of the rclpy-free simulation loop (``simulation.Simulation``) as the node drives it.

The bundled rocket with the default rates (IMU 1 kHz, baro 50 Hz, GNSS 10 Hz, mag 100 Hz,
truth 50 Hz, IIP 2 Hz), ignition at t = 0, stepped by ``next_time()`` / ``advance_to()``
exactly as the node's fast mode and the batch bag writer do (no ROS messages). Prints steps
per second and the real-time factor (simulated s per wall s) per stretch of flight and for
the whole flight to landing, and the machine's load average (2 shared cores: the figures
depend on it).

    .venv/bin/python bench/bench_simulation.py [--quick] [--profile N] [--dump FILE]

``--quick``: only the first 20 s of flight. ``--profile N``: cProfile the first ``N`` s of
flight and print the top functions. ``--dump FILE``: write every output of the whole flight
(repr of each item, full float precision) to FILE, to check that an optimisation changed no
value (compare two dumps with ``cmp``).
Target: >= 30x real time (so the node's fast mode clears 10x with its ROS publishing).
"""
import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '..'))

from forrocket_ros.config.loader import default_config_path, load_config  # noqa: E402
from forrocket_ros.core.state import Event  # noqa: E402
from forrocket_ros.simulation.loop import Simulation  # noqa: E402


def cpu_jiffies():
    """Return (busy, total) CPU jiffies of the whole machine from /proc/stat (or None)."""
    try:
        with open('/proc/stat') as f:
            v = [int(x) for x in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    idle = v[3] + (v[4] if len(v) > 4 else 0)
    return sum(v) - idle, sum(v)


def make_sim(config, seed=1):
    """Return a Simulation of ``config`` with the node's default rates, ignition at 0."""
    return Simulation(config, seed=seed, ignition_time=0.0, truth_rate=50.0, iip_rate=2.0)


def run(sim, t_end, sink=None):
    """Step ``sim`` to t_end [s] or the landing; return (steps, outputs, wall [s])."""
    steps = 0
    n_out = 0
    landed = False
    t0 = time.perf_counter()
    while not landed:
        t_next = sim.next_time()
        if t_next > t_end:
            break
        outputs = sim.advance_to(t_next)
        steps += 1
        n_out += len(outputs)
        for o in outputs:
            if isinstance(o.item, Event) and o.item.name == 'landing':
                landed = True
            if sink is not None:
                sink.write(f'{o.stamp!r} {o.item!r}\n')
    return steps, n_out, time.perf_counter() - t0


def report(label, sim_t0, sim, steps, n_out, wall):
    """Print one line of figures."""
    span = sim.t - sim_t0
    print(f'  {label:<28} {span:7.1f} s sim  {wall:6.2f} s wall  {steps / wall:8.0f} steps/s'
          f'  {n_out / wall:8.0f} outputs/s  x{span / wall:5.1f} real time')


def main():
    """Run the benchmark and print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--quick', action='store_true', help='first 20 s of flight only')
    parser.add_argument('--profile', type=float, default=0.0, metavar='N',
                        help='cProfile the first N s of flight instead')
    parser.add_argument('--dump', default=None, metavar='FILE',
                        help='write every output of the whole flight to FILE')
    args = parser.parse_args()
    config = load_config(default_config_path())
    print(f'load average: {" ".join(f"{x:.2f}" for x in os.getloadavg())} '
          f'on {os.cpu_count()} cores')
    if args.dump:
        with open(args.dump, 'w') as f:
            sim = make_sim(config)
            steps, n_out, wall = run(sim, 1e9, f)
        print(f'dumped {n_out} outputs of {steps} steps to {args.dump}')
        return
    if args.profile > 0.0:
        import cProfile
        import pstats
        sim = make_sim(config)
        prof = cProfile.Profile()
        prof.enable()
        run(sim, args.profile)
        prof.disable()
        pstats.Stats(prof).sort_stats('tottime').print_stats(25)
        return
    print('Simulation alone, bundled rocket, default rates, ignition at 0:')
    stretches = ((0.0, 6.0, 'boost 0-6 s'), (6.0, 20.0, 'coast 6-20 s'))
    if not args.quick:
        stretches += ((20.0, 60.0, 'coast/descent 20-60 s'),)
    sim = make_sim(config)
    j0 = cpu_jiffies()
    cpu0 = time.process_time()
    total_steps = total_out = 0
    total_wall = 0.0
    for _a, b, label in stretches:
        t0 = sim.t
        steps, n_out, wall = run(sim, b)
        report(label, t0, sim, steps, n_out, wall)
        total_steps += steps
        total_out += n_out
        total_wall += wall
    if not args.quick:
        t0 = sim.t
        steps, n_out, wall = run(sim, 1e9)
        report('descent to landing', t0, sim, steps, n_out, wall)
        total_steps += steps
        total_out += n_out
        total_wall += wall
    report('total', 0.0, sim, total_steps, total_out, total_wall)
    j1 = cpu_jiffies()
    if j0 is not None and j1 is not None and j1[1] > j0[1]:
        share = (j1[0] - j0[0]) / (j1[1] - j0[1]) * (os.cpu_count() or 1)
        own = (time.process_time() - cpu0) / total_wall
        print(f'  machine CPU busy during the run: {share:.2f} of {os.cpu_count()} cores '
              f'(this process {own:.2f}; the rest is other load)')
    print(f'  (phase at the end: {sim.phase}; target >= x30)')
    print(f'load average after: {" ".join(f"{x:.2f}" for x in os.getloadavg())}')


if __name__ == '__main__':
    main()
