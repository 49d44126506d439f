"""
MAVLink 2 byte transport over pymavlink-style connection URLs, robust against its peer.

URL forms (pymavlink's ``mavlink_connection`` spellings):

- ``udpout:HOST:PORT``: send datagrams to HOST:PORT (replies are read from the same socket);
- ``udpin:HOST:PORT`` (also ``udp:HOST:PORT``): bind HOST:PORT, answer the last sender;
- ``tcpin:HOST:PORT``: be the TCP server (PX4 connects to the simulator on 4560); a new
  connection replaces the current one (a restarted autopilot reconnects);
- ``tcp:HOST:PORT``: connect as a client, retrying every ``reconnect_interval`` seconds;
- a serial device with its baud rate: ``/dev/ttyUSB0,921600`` (pymavlink form),
  ``serial:/dev/ttyUSB0:921600``; raw 8N1 via termios (POSIX only), reopened if it vanishes.

Nothing the peer sends raises: a resynchronising frame parser (scan for a start marker,
check length and CRC with pymavlink's ``decode``, on failure skip one byte) turns garbage,
truncated frames, bad CRCs and unknown message ids into counters. Sockets are non-blocking;
sends to a peer that does not read are dropped whole (counted) rather than blocking the
simulation. ``clock`` is injectable (monotonic seconds) and only used for reconnect timing.
"""
import errno
import os
import select
import socket
import time

from forrocket_ros.errors import ConfigError
from pymavlink.dialects.v20 import common as mavlink

MARKER_V2 = 0xFD
MARKER_V1 = 0xFE
HEADER_V2 = 10
HEADER_V1 = 6
SIGNATURE_LEN = 13
MAX_DATAGRAM = 65535
TX_BUFFER_LIMIT = 1 << 18      # [bytes] unsent TCP / serial data kept before dropping frames
DEFAULT_BAUD = 115200          # pymavlink's default
ACCEPT_PERIOD = 0.02           # [s] tcpin: look for a new connection this often when busy

COUNTER_NAMES = (
    'bytes_in', 'bytes_out', 'messages_in', 'messages_out',
    'garbage_bytes',      # bytes that belong to no valid frame
    'crc_errors',         # candidate frames with a bad checksum
    'bad_frames',         # candidate frames rejected otherwise (length, flags, payload)
    'truncated_frames',   # frames cut short (datagram end, disconnect, resync past them)
    'unknown_messages',   # well-formed frames of message ids outside the common dialect
    'decode_exceptions',  # unexpected exceptions inside pymavlink's decoder (survived)
    'connects', 'disconnects', 'peer_changes', 'connect_failures',
    'send_errors', 'tx_dropped',
)


class Endpoint:
    """A parsed connection URL: ``kind`` in udpout, udpin, tcpin, tcp, serial."""

    __slots__ = ('kind', 'host', 'port', 'device', 'baud', 'url')

    def __init__(self, kind, url, host='', port=0, device='', baud=0):
        self.kind = kind
        self.url = url
        self.host = host
        self.port = port
        self.device = device
        self.baud = baud

    def __repr__(self):
        if self.kind == 'serial':
            return f'Endpoint(serial {self.device} @ {self.baud})'
        return f'Endpoint({self.kind} {self.host}:{self.port})'


def _host_port(url, rest, source, key):
    host, sep, port = rest.rpartition(':')
    if not sep or not host:
        raise ConfigError(source, key, url, 'expected HOST:PORT after the scheme')
    try:
        p = int(port)
    except ValueError:
        raise ConfigError(source, key, url, f'port {port!r} is not an integer') from None
    if not 0 < p < 65536:
        raise ConfigError(source, key, url, f'port {p} outside 1..65535')
    return host, p


def _baud(url, text, source, key):
    try:
        b = int(text)
    except ValueError:
        raise ConfigError(source, key, url, f'baud rate {text!r} is not an integer') from None
    if not hasattr(_termios(), f'B{b}'):
        raise ConfigError(source, key, url, f'baud rate {b} not supported by termios')
    return b


def _termios():
    import termios
    return termios


def parse_url(url, source='<mavlink_url>', key='mavlink_url'):
    """Parse a pymavlink-style connection URL into an ``Endpoint`` (ConfigError if bad)."""
    if not isinstance(url, str) or not url.strip():
        raise ConfigError(source, key, url, 'empty connection URL')
    url = url.strip()
    schemes = {'udpout:': 'udpout', 'udpin:': 'udpin', 'udp:': 'udpin', 'tcpin:': 'tcpin',
               'tcp:': 'tcp'}
    for prefix, kind in schemes.items():
        if url.startswith(prefix):
            host, port = _host_port(url, url[len(prefix):], source, key)
            return Endpoint(kind, url, host=host, port=port)
    if url.startswith('serial:'):
        rest = url[len('serial:'):]
        dev, sep, baud = rest.rpartition(':')
        if not sep:
            dev, baud = rest, str(DEFAULT_BAUD)
        if not dev:
            raise ConfigError(source, key, url, 'serial device missing')
        return Endpoint('serial', url, device=dev, baud=_baud(url, baud, source, key))
    if url.startswith('/') or url.upper().startswith('COM'):
        dev, sep, baud = url.partition(',')
        return Endpoint('serial', url, device=dev,
                        baud=_baud(url, baud if sep else str(DEFAULT_BAUD), source, key))
    raise ConfigError(source, key, url,
                      'expected udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT, '
                      'tcp:HOST:PORT or a serial device /dev/...[,BAUD]')


class FrameParser:
    """
    Resynchronising MAVLink 1/2 frame parser around pymavlink's ``MAVLink.decode``.

    ``feed(data)`` returns the decoded messages; everything else lands in ``counters``.
    Unlike pymavlink's own parser, a rejected candidate frame costs one byte, not the whole
    claimed length, so a valid frame right after garbage is still found.
    """

    def __init__(self, mav, counters):
        self._mav = mav
        self._c = counters
        self._buf = bytearray()

    def pending(self):
        """Return the number of buffered bytes not yet parsed [bytes]."""
        return len(self._buf)

    def reset(self):
        """Drop buffered bytes (a disconnect): a partial frame counts as truncated."""
        self._drop_rest()

    def end_of_datagram(self):
        """Close a datagram: nothing of it continues in the next one."""
        self._drop_rest()

    def _drop_rest(self):
        buf = self._buf
        if buf:
            if buf.find(MARKER_V2) >= 0 or buf.find(MARKER_V1) >= 0:
                self._c['truncated_frames'] += 1
            else:
                self._c['garbage_bytes'] += len(buf)
            self._buf = bytearray()

    def _frame_len(self, buf, i, n):
        """Return the frame length at i, 0 if not a plausible start, -1 if header incomplete."""
        if n - i < 3:
            return -1
        if buf[i] == MARKER_V2:
            flags = buf[i + 2]
            if flags & ~1:
                return 0
            return HEADER_V2 + buf[i + 1] + 2 + (SIGNATURE_LEN if flags & 1 else 0)
        return HEADER_V1 + buf[i + 1] + 2

    def _try_decode(self, buf, i, flen, n, count=True):
        """Decode buf[i:i+flen]; return (message or None, accepted length or -1 = wait)."""
        c = self._c
        frame = buf[i:i + flen]
        try:
            msg = self._mav.decode(frame)
        except mavlink.MAVError as err:
            if count:
                if 'CRC' in str(err):
                    c['crc_errors'] += 1
                else:
                    c['bad_frames'] += 1
            return None, 0
        except Exception:   # noqa: B902  (pymavlink raises odd types on some garbage)
            if count:
                c['decode_exceptions'] += 1
            return None, 0
        if isinstance(msg, mavlink.MAVLink_unknown):
            # No CRC check is possible without the message's CRC_EXTRA: accept the frame
            # only if another frame starts right after it (wait for that byte: -1).
            end = i + flen
            if end == n:
                return None, -1
            if buf[end] in (MARKER_V2, MARKER_V1):
                if count:
                    c['unknown_messages'] += 1
                return msg, flen
            if count:
                c['bad_frames'] += 1
            return None, 0
        return msg, flen

    def feed(self, data):
        """Add received bytes; return the list of complete, valid messages in them."""
        c = self._c
        buf = self._buf
        buf += data
        out = []
        n = len(buf)
        i = 0
        while i < n:
            j2 = buf.find(MARKER_V2, i)
            j1 = buf.find(MARKER_V1, i)
            j = j2 if j1 < 0 else (j1 if j2 < 0 else min(j1, j2))
            if j < 0:
                c['garbage_bytes'] += n - i
                i = n
                break
            if j > i:
                c['garbage_bytes'] += j - i
                i = j
            flen = self._frame_len(buf, i, n)
            if flen < 0:
                break
            if flen == 0:
                c['garbage_bytes'] += 1
                i += 1
                continue
            if n - i < flen:
                k = self._complete_frame_after(buf, i, n)
                if k < 0:
                    break           # wait for the rest of this frame
                c['truncated_frames'] += 1
                c['garbage_bytes'] += k - i
                i = k
                continue
            msg, used = self._try_decode(buf, i, flen, n)
            if used < 0:
                break               # an unknown-id frame: decide once the next byte is in
            if msg is None:
                c['garbage_bytes'] += 1
                i += 1
                continue
            i += used
            if not isinstance(msg, mavlink.MAVLink_unknown):
                out.append(msg)
        if i:
            del buf[:i]
        c['messages_in'] += len(out)
        return out

    def _complete_frame_after(self, buf, i, n):
        """
        Find a later start marker whose frame is complete and valid (known message, good CRC).

        Used while the candidate at ``i`` is still incomplete: if a valid frame starts
        inside it, the candidate was truncated (its sender gave up mid-frame) and waiting for
        its end would stall the link. Returns that frame's index or -1.
        """
        k = i + 1
        while k < n:
            j2 = buf.find(MARKER_V2, k)
            j1 = buf.find(MARKER_V1, k)
            j = j2 if j1 < 0 else (j1 if j2 < 0 else min(j1, j2))
            if j < 0:
                return -1
            flen = self._frame_len(buf, j, n)
            if flen > 0 and n - j >= flen:
                msg, used = self._try_decode(buf, j, flen, n, count=False)
                if used > 0 and not isinstance(msg, mavlink.MAVLink_unknown):
                    return j
            k = j + 1
        return -1


class Link:
    """
    One MAVLink connection (see the module docstring for URLs and behaviour).

    ``poll(timeout)`` reads what is there (waiting up to ``timeout`` [s] of wall time for
    the first bytes) and returns the decoded messages; ``send(msg)`` packs and writes one
    pymavlink message object (False if it could not be sent now); ``counters`` holds the
    robustness counters (``COUNTER_NAMES``); ``connected`` tells whether a peer is there
    (TCP connected, UDP peer heard from or ``udpout``, serial device open).
    ``on_connection(connected)`` is called on every connect / disconnect / peer change.
    """

    def __init__(self, url, system_id=1, component_id=1, source='<mavlink_url>',
                 key='mavlink_url', log=None, clock=time.monotonic, reconnect_interval=0.5,
                 on_connection=None):
        self.endpoint = parse_url(url, source, key)
        self.counters = dict.fromkeys(COUNTER_NAMES, 0)
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self._parser = FrameParser(self.mav, self.counters)
        self._log = log or (lambda text: None)
        self._clock = clock
        self.reconnect_interval = float(reconnect_interval)
        self.on_connection = on_connection
        self._sock = None          # data socket (udp, tcp data connection)
        self._listen = None        # tcpin listening socket
        self._fd = None            # serial file descriptor
        self._connecting = False   # tcp client connect in progress
        self._next_attempt = 0.0
        self._next_accept = 0.0
        self._peer = None          # udp peer address / tcp peer
        self._tx = bytearray()
        self.closed = False
        self._open()

    # ------------------------------------------------------------------ set-up
    def _open(self):
        ep = self.endpoint
        if ep.kind in ('udpout', 'udpin'):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.setblocking(False)
            if ep.kind == 'udpin':
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                self._bind(s, ep)
            else:
                self._peer = self._resolve(ep)
                self.counters['connects'] += 1
            self._sock = s
        elif ep.kind == 'tcpin':
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._bind(s, ep)
            s.listen(4)
            s.setblocking(False)
            self._listen = s
        elif ep.kind == 'tcp':
            self._start_connect()
        else:
            self._open_serial(initial=True)

    def _resolve(self, ep):
        try:
            return (socket.gethostbyname(ep.host), ep.port)
        except OSError as err:
            raise ConfigError('<mavlink_url>', 'mavlink_url', ep.url,
                              f'cannot resolve host {ep.host!r}: {err}') from None

    def _bind(self, s, ep):
        try:
            s.bind((ep.host, ep.port))
        except OSError as err:
            s.close()
            raise ConfigError('<mavlink_url>', 'mavlink_url', ep.url,
                              f'cannot bind {ep.host}:{ep.port}: {err.strerror}') from None

    def _start_connect(self):
        ep = self.endpoint
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setblocking(False)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        rc = s.connect_ex((ep.host, ep.port))
        if rc not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK):
            s.close()
            self.counters['connect_failures'] += 1
            self._next_attempt = self._clock() + self.reconnect_interval
            return
        self._sock = s
        self._connecting = rc != 0
        if rc == 0:
            self._connected_tcp()

    def _connected_tcp(self):
        self._connecting = False
        self.counters['connects'] += 1
        self._log(f'MAVLink: connected to {self.endpoint.host}:{self.endpoint.port}')
        self._notify(True)

    def _open_serial(self, initial=False):
        ep = self.endpoint
        termios = _termios()
        try:
            fd = os.open(ep.device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as err:
            if initial:
                raise ConfigError('<mavlink_url>', 'mavlink_url', ep.url,
                                  f'cannot open {ep.device}: {err.strerror}') from None
            self.counters['connect_failures'] += 1
            self._next_attempt = self._clock() + self.reconnect_interval
            return
        try:
            attrs = termios.tcgetattr(fd)
            speed = getattr(termios, f'B{ep.baud}')
            # raw 8N1, no flow control (cfmakeraw)
            attrs[0] &= ~(termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP
                          | termios.INLCR | termios.IGNCR | termios.ICRNL | termios.IXON
                          | termios.IXOFF)
            attrs[1] &= ~termios.OPOST
            attrs[2] &= ~(termios.CSIZE | termios.PARENB | termios.CSTOPB | termios.CRTSCTS)
            attrs[2] |= termios.CS8 | termios.CREAD | termios.CLOCAL
            attrs[3] &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG
                          | termios.IEXTEN)
            attrs[4] = speed
            attrs[5] = speed
            attrs[6][termios.VMIN] = 0
            attrs[6][termios.VTIME] = 0
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except (termios.error, OSError) as err:
            os.close(fd)
            if initial:
                raise ConfigError('<mavlink_url>', 'mavlink_url', ep.url,
                                  f'{ep.device} is not a usable serial port: {err}') from None
            self.counters['connect_failures'] += 1
            self._next_attempt = self._clock() + self.reconnect_interval
            return
        self._fd = fd
        self.counters['connects'] += 1
        self._notify(True)

    def _notify(self, connected):
        if self.on_connection is not None:
            self.on_connection(connected)

    # ------------------------------------------------------------------ state
    @property
    def connected(self):
        """Return True when there is a peer to talk to."""
        kind = self.endpoint.kind
        if kind == 'udpout':
            return self._sock is not None
        if kind == 'udpin':
            return self._peer is not None
        if kind in ('tcp', 'tcpin'):
            return self._sock is not None and not self._connecting
        return self._fd is not None

    def _drop_connection(self, reason):
        kind = self.endpoint.kind
        if kind in ('tcp', 'tcpin') and self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None
            self._connecting = False
            self._next_attempt = self._clock() + self.reconnect_interval
        elif kind == 'serial' and self._fd is not None:
            try:
                os.close(self._fd)
            except OSError:
                pass
            self._fd = None
            self._next_attempt = self._clock() + self.reconnect_interval
        else:
            return
        self._parser.reset()
        self._tx = bytearray()
        self.counters['disconnects'] += 1
        self._log(f'MAVLink: peer disconnected ({reason})')
        self._notify(False)

    def _maintain(self, listen_ready=False):
        """Accept / reconnect / finish a pending connect; never blocks."""
        kind = self.endpoint.kind
        if kind == 'tcpin':
            now = self._clock()
            if not listen_ready and now < self._next_accept:
                return                # accept() is a syscall: at most every ACCEPT_PERIOD
            self._next_accept = now + ACCEPT_PERIOD
            while True:
                try:
                    conn, addr = self._listen.accept()
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break
                conn.setblocking(False)
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                if self._sock is not None:
                    self._drop_connection('replaced by a new connection')
                self._sock = conn
                self._peer = addr
                self.counters['connects'] += 1
                self._log(f'MAVLink: accepted connection from {addr[0]}:{addr[1]}')
                self._notify(True)
        elif kind == 'tcp':
            if self._sock is None:
                if self._clock() >= self._next_attempt:
                    self._start_connect()
            elif self._connecting:
                _, w, _ = select.select([], [self._sock], [], 0)
                if w:
                    err = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
                    if err:
                        self._sock.close()
                        self._sock = None
                        self._connecting = False
                        self.counters['connect_failures'] += 1
                        self._next_attempt = self._clock() + self.reconnect_interval
                    else:
                        self._connected_tcp()
        elif kind == 'serial':
            if self._fd is None and self._clock() >= self._next_attempt:
                self._open_serial()

    def _read_fd(self):
        kind = self.endpoint.kind
        if kind == 'serial':
            return self._fd
        if kind in ('tcp', 'tcpin') and (self._sock is None or self._connecting):
            return None
        return self._sock

    # ------------------------------------------------------------------ I/O
    def poll(self, timeout=0.0):
        """Read everything available; wait up to ``timeout`` [s] for data. Returns messages."""
        if self.closed:
            return []
        self._maintain()
        self._flush()
        fds = []
        rd = self._read_fd()
        if rd is not None:
            fds.append(rd)
        if self._listen is not None:
            fds.append(self._listen)
        if timeout > 0.0:
            if fds:
                try:
                    r, _, _ = select.select(fds, [], [], timeout)
                except (OSError, ValueError):
                    r = []
                if self._listen is not None and self._listen in r:
                    self._maintain(listen_ready=True)
                    rd = self._read_fd()
            else:
                time.sleep(min(timeout, 0.01))
                self._maintain()
                rd = self._read_fd()
        if rd is None:
            return []
        return self._read_all()

    def _read_all(self):
        kind = self.endpoint.kind
        c = self.counters
        out = []
        for _ in range(256):          # bounded: a flooding peer cannot starve the caller
            if kind in ('udpout', 'udpin'):
                try:
                    data, addr = self._sock.recvfrom(MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError as err:
                    # ICMP port unreachable from an earlier send (no listener yet)
                    if err.errno != errno.ECONNREFUSED:
                        c['send_errors'] += 1
                    break
                if kind == 'udpin' and addr != self._peer:
                    if self._peer is None:
                        c['connects'] += 1
                    else:
                        c['peer_changes'] += 1
                    self._peer = addr
                    self._notify(True)
                c['bytes_in'] += len(data)
                out.extend(self._parser.feed(data))
                self._parser.end_of_datagram()
            elif kind == 'serial':
                if self._fd is None:
                    break
                try:
                    data = os.read(self._fd, 4096)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError as err:
                    self._drop_connection(f'serial read: {err.strerror}')
                    break
                if not data:
                    break
                c['bytes_in'] += len(data)
                out.extend(self._parser.feed(data))
            else:
                if self._sock is None:
                    break
                try:
                    data = self._sock.recv(65536)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError as err:
                    self._drop_connection(f'recv: {err.strerror}')
                    break
                if not data:
                    self._drop_connection('closed by peer')
                    break
                c['bytes_in'] += len(data)
                out.extend(self._parser.feed(data))
                if len(data) < 65536:
                    break             # drained (what comes later is read by the next poll)
        return out

    def fileno(self):
        """Return the descriptor to wait on for incoming data (or None)."""
        return self._read_fd()

    def send(self, msg):
        """Pack and send a pymavlink message object; True if written or queued whole."""
        if self.closed:
            return False
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        return self.write(buf)

    def write(self, buf):
        """Send raw bytes (one or more whole frames); True if written or queued."""
        c = self.counters
        kind = self.endpoint.kind
        if kind in ('udpout', 'udpin'):
            if self._peer is None:
                c['tx_dropped'] += 1
                return False
            try:
                self._sock.sendto(buf, self._peer)
            except (BlockingIOError, InterruptedError):
                c['tx_dropped'] += 1
                return False
            except OSError:
                c['send_errors'] += 1
                return False
            c['bytes_out'] += len(buf)
            c['messages_out'] += 1
            return True
        if not self.connected:
            c['tx_dropped'] += 1
            return False
        if len(self._tx) + len(buf) > TX_BUFFER_LIMIT:
            c['tx_dropped'] += 1
            self._flush()
            return False
        self._tx += buf
        c['messages_out'] += 1
        self._flush()
        return True

    def _flush(self):
        if not self._tx:
            return
        kind = self.endpoint.kind
        try:
            if kind == 'serial':
                if self._fd is None:
                    return
                n = os.write(self._fd, self._tx)
            else:
                if self._sock is None or self._connecting:
                    return
                n = self._sock.send(self._tx)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as err:
            self.counters['send_errors'] += 1
            self._drop_connection(f'send: {err.strerror}')
            return
        self.counters['bytes_out'] += n
        del self._tx[:n]

    def close(self):
        """Close every descriptor (idempotent)."""
        if self.closed:
            return
        self.closed = True
        for s in (self._sock, self._listen):
            if s is not None:
                try:
                    s.close()
                except OSError:
                    pass
        if self._fd is not None:
            try:
                os.close(self._fd)
            except OSError:
                pass
        self._sock = self._listen = self._fd = None
