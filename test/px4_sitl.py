"""
The real PX4 SITL for end-to-end tests and benchmarks: find it, start it, stop it, talk to it.

Where PX4 comes from: a system install when there is one (``PX4_SITL_BIN`` = the ``px4``
binary of a ``px4_sitl_default`` build, or ``px4`` on PATH, with its ``etc`` beside ``bin``),
else the kit the CI lays out beside the repository, ``REPO.parent / 'shared' / 'tools' /
'px4-sitl' / 'px4-sitl.sh'`` (or beside the nearest ancestor that has one). ``find_px4()``
returns None when neither exists (tests skip with that reason).

Ports: PX4 instance N (``px4 -i N``) connects to the simulator on TCP 4560 + N, its GCS link
listens on UDP 18570 + N, and it locks ``/tmp/px4_lock-N`` (its shell commands find it by
that number). The tests take a free instance (``free_instance()``: not 0, the one a developer's
PX4 or another checkout's tests use by default), so PX4 runs on one host do not meet, and
their ground station (``Gcs(instance=N)``) talks to that PX4's GCS port from a port of its own
instead of listening on the shared 14550. ``Px4.stop()`` (SIGINT, then SIGKILL of its process
group) always runs on teardown.

Parameters: ``read_params(path)`` reads ``config/px4_rocket.params`` (``NAME VALUE  # why``
lines); ``Px4(..., params=...)`` passes them as ``PX4_PARAM_<NAME>`` (PX4's start-up runs
``param set`` for each, after its own ``param set-default``s).
"""
import fcntl
import os
from pathlib import Path
import shutil
import signal
import socket
import subprocess
import threading
import time

from pymavlink import mavutil

REPO = Path(__file__).resolve().parent.parent
KIT_PATH = Path('shared') / 'tools' / 'px4-sitl' / 'px4-sitl.sh'


def _kit():
    """Return the kit beside the repository (CI: REPO.parent / shared) or an ancestor."""
    for parent in REPO.parents:   # a git worktree may sit one level deeper than a clone
        if (parent / KIT_PATH).is_file():
            return parent / KIT_PATH
    return REPO.parent / KIT_PATH


KIT = _kit()
PARAMS_FILE = REPO / 'config' / 'px4_rocket.params'
SIM_PORT = 4560             # PX4 connects to the simulator here (TCP, + instance)
GCS_PORT = 14550            # PX4's GCS link sends here (UDP) until a ground station speaks
GCS_LOCAL_PORT = 18570      # PX4's GCS link listens here (UDP, + instance)
LOCK_FILE = '/tmp/px4_lock-{}'   # PX4's own lock: a running PX4 instance N holds it


def _port_free(kind, port):
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(('127.0.0.1', port))
        except OSError:
            return False
    return True


def instance_free(n):
    """Return True when PX4 instance ``n`` is not running here and its ports are free."""
    try:
        fd = os.open(LOCK_FILE.format(n), os.O_RDWR | os.O_CREAT, 0o666)
    except OSError:
        return False
    try:
        fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)     # what PX4 takes (fcntl F_SETLK)
        fcntl.lockf(fd, fcntl.LOCK_UN)
    except OSError:
        return False
    finally:
        os.close(fd)
    return (_port_free(socket.SOCK_STREAM, SIM_PORT + n)
            and _port_free(socket.SOCK_DGRAM, GCS_LOCAL_PORT + n))


def free_instance(first=1, last=9):
    """Return a PX4 instance number in first..last that nothing on this host uses."""
    start = first + os.getpid() % (last - first + 1)      # runs side by side try apart
    for k in range(last - first + 1):
        n = first + (start - first + k) % (last - first + 1)
        if instance_free(n):
            return n
    raise RuntimeError(f'no free PX4 instance in {first}..{last} (ports {SIM_PORT + first}..)')


def read_params(path=PARAMS_FILE):
    """Return ``{NAME: VALUE}`` (strings) from a ``NAME VALUE  # comment`` file."""
    out = {}
    for line in Path(path).read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        name, value = line.split()
        out[name] = value
    return out


def find_px4():
    """Return ``('system', px4 binary)`` or ``('kit', px4-sitl.sh)``, or None."""
    given = os.environ.get('PX4_SITL_BIN') or shutil.which('px4')
    if given:
        binary = Path(given).resolve()
        if (binary.parent.parent / 'etc' / 'init.d-posix' / 'rcS').is_file():
            return 'system', binary
    if KIT.is_file():
        return 'kit', KIT
    return None


def skip_reason():
    """Return why PX4 tests cannot run here (None when they can)."""
    if find_px4() is None:
        return (f'no PX4 SITL: no system install (PX4_SITL_BIN / px4 on PATH) and no kit at '
                f'{KIT}')
    return None


class Px4:
    """One PX4 SITL process (none_iris airframe, simulator on TCP 4560 + instance)."""

    def __init__(self, workdir, params=None, instance=0):
        """Start PX4 ``instance`` in ``workdir`` (fresh: clean parameters) with ``params``."""
        found = find_px4()
        if found is None:
            raise RuntimeError(skip_reason())
        self.kind, path = found
        self.instance = int(instance)
        self.sim_port = SIM_PORT + self.instance
        self.workdir = Path(workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.rootfs = self.workdir / 'rootfs'
        env = dict(os.environ)
        env.setdefault('PX4_SIM_MODEL', 'none_iris')
        for name, value in (params or {}).items():
            env[f'PX4_PARAM_{name}'] = str(value)
        self.log_path = self.workdir / 'px4.log'
        self._log = open(self.log_path, 'w')
        if self.kind == 'kit':
            cmd = [str(path), str(self.workdir), '-i', str(self.instance)]
            self.bin_dir = self.workdir / 'px4' / 'bin'
            cwd = self.workdir
        else:
            self.rootfs.mkdir(exist_ok=True)
            etc = self.rootfs / 'etc'
            if not etc.exists():
                etc.symlink_to(path.parent.parent / 'etc')
            cmd = [str(path), '-d', '-i', str(self.instance)]
            self.bin_dir = path.parent
            cwd = self.rootfs
        self.proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdin=subprocess.DEVNULL,
                                     stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)

    def alive(self):
        """Return True while PX4 runs."""
        return self.proc.poll() is None

    def output(self):
        """Return PX4's console output so far."""
        self._log.flush()
        return self.log_path.read_text(errors='replace')

    def shell(self, *args, timeout=10.0):
        """Run a PX4 shell command (``'commander', 'status'``) and return its output."""
        result = subprocess.run([str(self.bin_dir / f'px4-{args[0]}'), '--instance',
                                 str(self.instance), *args[1:]],
                                cwd=self.rootfs, capture_output=True, text=True,
                                timeout=timeout)
        return result.stdout + result.stderr

    def ulogs(self):
        """Return the ULog files PX4 wrote, oldest first."""
        return sorted((self.rootfs / 'log').glob('*/*.ulg'))

    def stop(self, timeout=10.0):
        """
        SIGINT, then SIGKILL of the process group; idempotent.

        A PX4 still waiting for its simulator (its start-up script blocked, no log open)
        ignores SIGINT: it is given 1 s, not ``timeout``.
        """
        if self.proc.poll() is None and 'Simulator connected' not in self.output():
            timeout = min(timeout, 1.0)
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(signal.SIGINT)
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                pass
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait(timeout=timeout)
        self._log.close()


class Gcs:
    """
    A MAVLink ground station on PX4's GCS link, read by a background thread.

    Records HEARTBEATs of PX4 (armed state), ALTITUDE (``time_usec`` [us], ``altitude_local``
    [m]), COMMAND_ACKs, STATUSTEXTs. Use ``request_altitude`` then read ``altitudes``.

    ``instance=None``: listens on UDP 14550, where PX4 instance 0 sends (QGroundControl's
    way). ``instance=N``: sends its HEARTBEAT (1 Hz, 20 Hz until PX4 answers) to PX4 N's GCS
    port 18570 + N from a port of its own; PX4 takes the first sender on loopback as its
    partner and answers there. Only messages of that PX4 (system id N + 1) are recorded.
    """

    def __init__(self, port=GCS_PORT, instance=None):
        """Start the ground station (see the class); PX4 answers to our address."""
        if instance is None:
            url, self.system = f'udpin:127.0.0.1:{port}', 1
        else:
            url, self.system = f'udpout:127.0.0.1:{GCS_LOCAL_PORT + instance}', instance + 1
        self.conn = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self._beats = instance is not None
        self._send_lock = threading.Lock()
        self.lock = threading.Lock()
        self.altitudes = []        # (wall time, time_usec, altitude_local)
        self.acks = []             # (wall time, command, result)
        self.texts = []
        self.armed = False
        self.heartbeats = 0
        self.first_armed = None    # wall time [s, monotonic] of the first armed HEARTBEAT
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        if self._beats:
            self._beat_thread = threading.Thread(target=self._beat, daemon=True)
            self._beat_thread.start()

    def _beat(self):
        while not self._stop:
            with self._send_lock:
                self.conn.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                             mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            time.sleep(1.0 if self.heartbeats else 0.05)

    def _run(self):
        while not self._stop:
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.2)
            except OSError:
                continue
            if m is None or m.get_srcSystem() != self.system:
                continue
            t = m.get_type()
            now = time.monotonic()
            with self.lock:
                if t == 'HEARTBEAT' and m.get_srcComponent() == 1:
                    self.heartbeats += 1
                    self.armed = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                    if self.armed and self.first_armed is None:
                        self.first_armed = now
                elif t == 'ALTITUDE':
                    self.altitudes.append((now, m.time_usec, m.altitude_local))
                elif t == 'COMMAND_ACK':
                    self.acks.append((now, m.command, m.result))
                elif t == 'STATUSTEXT':
                    self.texts.append(m.text)

    def command(self, command, *params):
        """Send COMMAND_LONG ``command`` to PX4 (system 1, component 1)."""
        p = list(params) + [0.0] * (7 - len(params))
        with self._send_lock:
            self.conn.mav.command_long_send(self.system, 1, command, 0, *p)

    def request_altitude(self, rate=20.0):
        """Ask PX4 for ALTITUDE (141) at ``rate`` [Hz] (MAV_CMD_SET_MESSAGE_INTERVAL)."""
        self.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 141, 1.0e6 / rate)

    def arm(self):
        """Send MAV_CMD_COMPONENT_ARM_DISARM 1."""
        self.command(mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def set_actuators(self, *values):
        """MAV_CMD_DO_SET_ACTUATOR: Offboard Actuator Set 1..6 to ``values`` (-1..1)."""
        self.command(mavutil.mavlink.MAV_CMD_DO_SET_ACTUATOR, *values)

    def ack(self, command, since=0.0):
        """Return the result of the first COMMAND_ACK of ``command`` after ``since``."""
        with self.lock:
            for t, c, r in self.acks:
                if c == command and t >= since:
                    return r
        return None

    def close(self):
        """Stop the reader and close the socket."""
        self._stop = True
        self._thread.join(timeout=2.0)
        if self._beats:
            self._beat_thread.join(timeout=2.0)
        self.conn.close()
