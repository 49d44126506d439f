"""
Benchmark: lockstep with the real PX4 SITL as the peer, and with the test peer.

The bridge (in this process, tcpin:127.0.0.1:4560, the bridge's defaults: HIL_SENSOR at
250 Hz from the 1 kHz IMU) flies the PX4 test rocket (``test/data/px4_rocket.yaml``,
ignition at 10 s of flight time, no GCS) for ``--seconds`` of simulation time, as fast as
lockstep allows (no pacing). Peers: PX4 SITL (``test/px4_sitl.py``: system install or the
kit beside the repository; ``config/px4_rocket.params``), then ``test/mavlink_peer.py
--mode lockstep`` (pymavlink, answers every HIL_SENSOR). Reports lockstep steps (answered
HIL_SENSORs) per wall second, the real-time factor (simulated s per wall s) and stalls.

Run: ``python bench/bench_px4.py`` (``--seconds 20`` for a shorter run). The issue's figure,
measured by hand: about 1 900 steps/s at 250 Hz, 7.5x real time with PX4.
"""
import argparse
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / 'test'))

ROCKET = REPO / 'test' / 'data' / 'px4_rocket.yaml'


def fly(bridge, sim, seconds):
    """Run lockstep for ``seconds`` of simulation time after engagement; return figures."""
    end = time.monotonic() + 60.0
    while not bridge.lockstep_engaged and time.monotonic() < end:
        bridge.advance_to(sim.t + 0.004, wall_budget=0.25)
    if not bridge.lockstep_engaged:
        raise RuntimeError('lockstep never engaged')
    c0 = bridge.counters['lockstep_steps']
    t_sim0 = sim.t
    t0 = time.perf_counter()
    while sim.t < t_sim0 + seconds:
        bridge.advance_to(min(sim.t + 0.05, t_sim0 + seconds), wall_budget=0.25)
    wall = time.perf_counter() - t0
    steps = bridge.counters['lockstep_steps'] - c0
    return {'steps': steps, 'wall_s': wall, 'steps_per_s': steps / wall,
            'real_time_factor': (sim.t - t_sim0) / wall,
            'stalls': bridge.counters['lockstep_stalls'],
            'adaptations': bridge.counters['lockstep_adaptations']}


def simulation():
    from forrocket_ros.config.loader import load_config
    from forrocket_ros.simulation.loop import Simulation
    return Simulation(load_config(str(ROCKET)), seed=1, ignition_time=10.0, truth_rate=0.0,
                      iip_rate=0.0)


def bench_px4(seconds):
    import px4_sitl
    from forrocket_ros.mavlink.bridge import MavlinkBridge
    if px4_sitl.skip_reason():
        return None
    sim = simulation()
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{px4_sitl.SIM_PORT}', sim)
    work = Path(tempfile.mkdtemp(prefix='bench_px4_'))
    px4 = px4_sitl.Px4(work, px4_sitl.read_params())
    try:
        if not bridge.wait_for_peer(timeout=60.0):
            raise RuntimeError('PX4 did not connect:\n' + px4.output()[-2000:])
        return fly(bridge, sim, seconds)
    finally:
        bridge.close()
        px4.stop()
        shutil.rmtree(work, ignore_errors=True)


def bench_test_peer(seconds):
    from forrocket_ros.mavlink.bridge import MavlinkBridge
    from test_mavlink_link import free_port
    port = free_port()
    sim = simulation()
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{port}', sim)
    peer = subprocess.Popen([sys.executable, str(REPO / 'test' / 'mavlink_peer.py'), '--url',
                             f'tcp:127.0.0.1:{port}', '--mode', 'lockstep', '--prime',
                             '--sensors', str(int(seconds * 250) + 500), '--max-wall', '300'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        if not bridge.wait_for_peer(timeout=30.0):
            raise RuntimeError('the test peer did not connect')
        return fly(bridge, sim, seconds)
    finally:
        bridge.close()
        peer.kill()
        peer.wait()


def report(name, r):
    if r is None:
        print(f'{name}: skipped (no PX4 SITL)')
        return
    print(f"{name}: {r['steps']} lockstep steps in {r['wall_s']:.1f} s = "
          f"{r['steps_per_s']:.0f} steps/s, x{r['real_time_factor']:.2f} real time, "
          f"{r['stalls']} stalls, {r['adaptations']} adaptations")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=40.0,
                    help='simulated seconds per peer (default 40: pad, boost, coast, descent)')
    args = ap.parse_args()
    report('PX4 SITL (250 Hz HIL_SENSOR)', bench_px4(args.seconds))
    report('test peer (pymavlink, 250 Hz)', bench_test_peer(args.seconds))
    return 0


if __name__ == '__main__':
    sys.exit(main())
