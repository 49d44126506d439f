"""
The real PX4 SITL for end-to-end tests and benchmarks: find it, start it, stop it, talk to it.

Where PX4 comes from: a system install when there is one (``PX4_SITL_BIN`` = the ``px4``
binary of a ``px4_sitl_default`` build, or ``px4`` on PATH, with its ``etc`` beside ``bin``),
else the kit the CI lays out beside the repository, ``REPO.parent / 'shared' / 'tools' /
'px4-sitl' / 'px4-sitl.sh'`` (or beside the nearest ancestor that has one). ``find_px4()``
returns None when neither exists (tests skip with that reason).

PX4 uses fixed ports (it connects to the simulator on TCP 4560; its GCS link sends to UDP
14550): one PX4 at a time. ``Px4.stop()`` (SIGINT, then SIGKILL of its process group) always
runs on teardown.

Parameters: ``read_params(path)`` reads ``config/px4_rocket.params`` (``NAME VALUE  # why``
lines); ``Px4(..., params=...)`` passes them as ``PX4_PARAM_<NAME>`` (PX4's start-up runs
``param set`` for each, after its own ``param set-default``s).
"""
import os
from pathlib import Path
import shutil
import signal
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
SIM_PORT = 4560             # PX4 connects to the simulator here (TCP, instance 0)
GCS_PORT = 14550            # PX4's GCS link sends here (UDP)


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
    """One PX4 SITL process (none_iris airframe, simulator on TCP 4560) in ``workdir``."""

    def __init__(self, workdir, params=None):
        """Start PX4 in ``workdir`` (fresh: clean parameters) with ``params`` {NAME: VALUE}."""
        found = find_px4()
        if found is None:
            raise RuntimeError(skip_reason())
        self.kind, path = found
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
            cmd = [str(path), str(self.workdir)]
            self.bin_dir = self.workdir / 'px4' / 'bin'
            cwd = self.workdir
        else:
            self.rootfs.mkdir(exist_ok=True)
            etc = self.rootfs / 'etc'
            if not etc.exists():
                etc.symlink_to(path.parent.parent / 'etc')
            cmd = [str(path), '-d']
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
        result = subprocess.run([str(self.bin_dir / f'px4-{args[0]}'), *args[1:]],
                                cwd=self.rootfs, capture_output=True, text=True,
                                timeout=timeout)
        return result.stdout + result.stderr

    def ulogs(self):
        """Return the ULog files PX4 wrote, oldest first."""
        return sorted((self.rootfs / 'log').glob('*/*.ulg'))

    def stop(self, timeout=10.0):
        """SIGINT, then SIGKILL of the process group; idempotent."""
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
    A MAVLink ground station on PX4's GCS link (UDP 14550), read by a background thread.

    Records HEARTBEATs of PX4 (armed state), ALTITUDE (``time_usec`` [us], ``altitude_local``
    [m]), COMMAND_ACKs, STATUSTEXTs. Use ``request_altitude`` then read ``altitudes``.
    """

    def __init__(self, port=GCS_PORT):
        """Listen on 127.0.0.1:``port``; PX4 sends there and answers to our address."""
        self.conn = mavutil.mavlink_connection(f'udpin:127.0.0.1:{port}', source_system=255,
                                               source_component=190)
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

    def _run(self):
        while not self._stop:
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.2)
            except OSError:
                continue
            if m is None or m.get_srcSystem() != 1:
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
        self.conn.mav.command_long_send(1, 1, command, 0, *p)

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
        self.conn.close()
