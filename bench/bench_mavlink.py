"""
Benchmark of the MAVLink HIL bridge.

1. Lockstep over TCP loopback: the bridge (tcpin) drives the bundled rocket (ignition at
   1 s, IMU at its configured 1 kHz) while a minimal peer process (raw socket, frame
   splitting only) answers every HIL_SENSOR with one HIL_ACTUATOR_CONTROLS. Reports lockstep
   steps per second of wall time, and the simulation's own stepping rate without MAVLink
   for comparison (the difference is the bridge + transport + peer cost per step).
2. A 1 kHz HIL_SENSOR stream over UDP for ~10 s in real time (real-time factor 1): a peer
   process counts every HIL_SENSOR, checks MAVLink sequence numbers (every frame the bridge
   sends shares one counter, so any lost datagram shows as a jump) and ``time_usec`` steps
   (exactly 1000 us), and the wall-clock arrival intervals.

Run: ``python bench/bench_mavlink.py`` (``--quick`` for a short run). Targets: >= 2 000
lockstep steps/s; no gaps at 1 kHz.
"""
import argparse
import json
from pathlib import Path
import socket
import struct
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

HIL_SENSOR_ID = 107


def split_frames(buf):
    """Yield (msgid, seq, payload) of complete MAVLink 2 frames in ``buf``; return the rest."""
    frames = []
    i = 0
    n = len(buf)
    while True:
        j = buf.find(b'\xfd', i)
        if j < 0 or n - j < 10:
            i = n if j < 0 else j
            break
        plen = buf[j + 1]
        flen = 12 + plen + (13 if buf[j + 2] & 1 else 0)
        if n - j < flen:
            i = j
            break
        seq = buf[j + 4]
        msgid = buf[j + 7] | (buf[j + 8] << 8) | (buf[j + 9] << 16)
        frames.append((msgid, seq, bytes(buf[j + 10:j + 10 + plen])))
        i = j + flen
    return frames, buf[i:]


def time_usec_of(payload):
    return struct.unpack_from('<Q', payload.ljust(8, b'\0'))[0]


def peer_tcp(port, steps):
    """Minimal lockstep autopilot: answer each HIL_SENSOR, stop after ``steps``."""
    from pymavlink.dialects.v20 import common as mavlink
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    s = socket.create_connection(('127.0.0.1', port))
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    controls = [0.0] * 16
    buf = b''
    n = 0
    while n < steps:
        data = s.recv(65536)
        if not data:
            break
        frames, buf = split_frames(buf + data)
        for msgid, _, payload in frames:
            if msgid == HIL_SENSOR_ID:
                n += 1
                msg = mavlink.MAVLink_hil_actuator_controls_message(
                    time_usec_of(payload), controls, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 1)
                s.sendall(msg.pack(mav))
                mav.seq = (mav.seq + 1) & 0xFF
    s.close()
    print(json.dumps({'answered': n}))


def peer_udp(port, seconds):
    """Count HIL_SENSOR datagrams for ``seconds``; check sequence and time_usec gaps."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    s.bind(('127.0.0.1', port))
    s.settimeout(0.2)
    sys.stderr.write('READY\n')
    sys.stderr.flush()
    last_seq = last_t = None
    seq_gaps = t_gaps = n = 0
    arrivals = []
    end = None
    while end is None or time.monotonic() < end:
        try:
            data = s.recv(65536)
        except socket.timeout:
            if end is not None:
                continue
            continue
        now = time.monotonic()
        if end is None:
            end = now + seconds
        frames, _ = split_frames(data)
        for msgid, seq, payload in frames:
            if last_seq is not None and seq != (last_seq + 1) & 0xFF:
                seq_gaps += 1
            last_seq = seq
            if msgid != HIL_SENSOR_ID:
                continue
            t = time_usec_of(payload)
            if last_t is not None and t - last_t != 1000:
                t_gaps += 1
            last_t = t
            n += 1
            arrivals.append(now)
    gaps = sorted(b - a for a, b in zip(arrivals, arrivals[1:]))
    pct = (lambda f: gaps[min(len(gaps) - 1, int(f * len(gaps)))] if gaps else 0.0)
    print(json.dumps({'received': n, 'seq_gaps': seq_gaps, 'time_gaps': t_gaps,
                      'interval_p50_ms': pct(0.5) * 1e3, 'interval_p99_ms': pct(0.99) * 1e3,
                      'interval_max_ms': (gaps[-1] if gaps else 0.0) * 1e3,
                      'span_s': (arrivals[-1] - arrivals[0]) if arrivals else 0.0}))


def free_port(kind):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


def bench_lockstep(steps):
    from forrocket_ros.config.loader import load_config
    from forrocket_ros.mavlink.bridge import BridgeParams, MavlinkBridge
    from forrocket_ros.simulation.loop import Simulation
    config = load_config(None)
    # the simulation alone, same schedule
    sim = Simulation(config, seed=1, ignition_time=1.0, truth_rate=0.0, iip_rate=0.0)
    t0 = time.perf_counter()
    n = 0
    while n < steps:
        sim.advance_to(sim.next_time())
        n += 1
    alone = n / (time.perf_counter() - t0)

    sim = Simulation(config, seed=1, ignition_time=1.0, truth_rate=0.0, iip_rate=0.0)
    port = free_port(socket.SOCK_STREAM)
    # one HIL_SENSOR per 1 kHz IMU sample (bench_px4.py: the 250 Hz default)
    bridge = MavlinkBridge(f'tcpin:127.0.0.1:{port}', sim, BridgeParams(sensor_rate=0.0))
    peer = subprocess.Popen([sys.executable, __file__, '--peer-tcp', str(port),
                             '--steps', str(steps + 200)], stdout=subprocess.PIPE, text=True)
    try:
        bridge.wait_for_peer(timeout=20.0)
        while not bridge.lockstep_engaged:           # free-running until the first answer
            bridge.advance_to(sim.t + 0.001)
        c0 = bridge.counters['lockstep_steps']
        t_sim0 = sim.t
        t0 = time.perf_counter()
        while bridge.counters['lockstep_steps'] - c0 < steps:
            bridge.advance_to(sim.t + 0.05)
        wall = time.perf_counter() - t0
        done = bridge.counters['lockstep_steps'] - c0
        stalls = bridge.counters['lockstep_stalls']
        sim_span = sim.t - t_sim0
    finally:
        bridge.close()
        peer.wait(timeout=30)
    return {'lockstep_steps': done, 'wall_s': wall, 'steps_per_s': done / wall,
            'sim_alone_steps_per_s': alone, 'sim_seconds': sim_span,
            'real_time_factor': sim_span / wall, 'stalls': stalls,
            'bridge_us_per_step': 1e6 * (wall / done - 1.0 / alone)}


def bench_udp_stream(seconds):
    from forrocket_ros.config.loader import load_config
    from forrocket_ros.mavlink.bridge import BridgeParams, MavlinkBridge
    from forrocket_ros.simulation.loop import Simulation
    config = load_config(None)
    port = free_port(socket.SOCK_DGRAM)
    peer = subprocess.Popen([sys.executable, __file__, '--peer-udp', str(port), '--seconds',
                             str(seconds)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    assert peer.stderr.readline().strip() == 'READY'
    sim = Simulation(config, seed=1, ignition_time=1.0, truth_rate=0.0, iip_rate=0.0)
    bridge = MavlinkBridge(f'udpout:127.0.0.1:{port}', sim,
                           BridgeParams(lockstep='off', sensor_rate=0.0))   # 1 kHz
    try:
        bridge.run(duration=seconds + 1.0, real_time_factor=1.0, until_landed=False)
        sent = bridge.counters['hil_sensor_sent']
        dropped = bridge.link.counters['tx_dropped'] + bridge.link.counters['send_errors']
    finally:
        bridge.close()
    out, _ = peer.communicate(timeout=30)
    result = json.loads(out.strip().splitlines()[-1])
    result.update(sent=sent, tx_dropped=dropped, expected=int(seconds * 1000))
    return result


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--peer-tcp', type=int)
    ap.add_argument('--peer-udp', type=int)
    ap.add_argument('--steps', type=int, default=20000)
    ap.add_argument('--seconds', type=float, default=10.0)
    args = ap.parse_args()
    if args.peer_tcp:
        return peer_tcp(args.peer_tcp, args.steps)
    if args.peer_udp:
        return peer_udp(args.peer_udp, args.seconds)
    steps = 3000 if args.quick else args.steps
    seconds = 2.0 if args.quick else args.seconds
    r = bench_lockstep(steps)
    print(f"lockstep over TCP loopback (bundled rocket, IMU 1 kHz): {r['lockstep_steps']} "
          f"steps in {r['wall_s']:.2f} s = {r['steps_per_s']:.0f} steps/s "
          f"(x{r['real_time_factor']:.2f} real time, {r['stalls']} stalls); simulation "
          f"alone {r['sim_alone_steps_per_s']:.0f} steps/s; bridge+transport+peer "
          f"{r['bridge_us_per_step']:.0f} us/step  [target >= 2000 steps/s]")
    u = bench_udp_stream(seconds)
    print(f"UDP 1 kHz HIL_SENSOR stream, {seconds:g} s real time: received {u['received']} "
          f"(sent {u['sent']}, ~{u['expected']} expected), sequence gaps {u['seq_gaps']}, "
          f"time_usec gaps {u['time_gaps']}, tx dropped {u['tx_dropped']}; arrival interval "
          f"p50 {u['interval_p50_ms']:.3f} ms, p99 {u['interval_p99_ms']:.3f} ms, max "
          f"{u['interval_max_ms']:.2f} ms  [target: no gaps]")
    ok = r['steps_per_s'] >= 2000 and u['seq_gaps'] == 0 and u['time_gaps'] == 0
    print('PASS' if ok else 'BELOW TARGET')
    return 0


if __name__ == '__main__':
    sys.exit(main())
