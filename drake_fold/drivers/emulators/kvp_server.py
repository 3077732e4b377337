"""KukaVarProxy server with a simulated KRC running our KRL streaming loop (hw/kuka/).

Speaks the OpenShowVar wire format on 127.0.0.1. The simulated KRC mirrors
``hw/kuka/df_stream.src``: when ``DF_SEQ`` changes it moves towards ``DF_TARGET``; if
``DF_SEQ`` stays unchanged for ``watchdog`` seconds it holds where the arm is. The arm tracks
its target with a first-order lag at the datasheet joint speeds. Unknown variables come back
empty with status 1, as the real server does.

Faults: ``disconnect`` (drop clients, refuse new ones), ``timeout`` (swallow requests without
replying), ``garbled`` (reply with junk bytes), ``empty`` (empty value for every read).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import numpy as np

from drake_fold import kinematics
from drake_fold.drivers import kvp_protocol as kvp
from drake_fold.drivers.emulators.faults import LOOPBACK, FaultSwitch, track_first_order

FAULTS = ("disconnect", "timeout", "garbled", "empty")


class SimulatedKrc:
    """Joint state of the emulated KRC and its KRL variables (thread-safe).

    Args:
        q0: initial joints [rad].
        tau: tracking time constant [s].
        watchdog: hold when ``DF_SEQ`` is unchanged this long [s].
        period: interpolation cycle [s].
    """

    def __init__(self, q0: np.ndarray, tau: float = 0.03, watchdog: float = 0.25,
                 period: float = 0.004):
        self.q = np.asarray(q0, dtype=float).copy()
        self.target = self.q.copy()
        self.tau, self.watchdog, self.period = tau, watchdog, period
        self.vars: dict[str, str] = {"DF_SEQ": "0", "DF_ACK": "0", "DF_MODE": "1",
                                     "DF_TARGET": kvp.format_e6axis(kvp.joints_to_axes(self.q))}
        self.lock = threading.Lock()
        self._last_seq = 0
        self._last_seq_time = time.monotonic()
        self.holding = False
        #: (monotonic time, seq) of every new DF_SEQ the loop picked up.
        self.seq_log: list[tuple[float, int]] = []
        #: (monotonic time, target copy) of every new target from the driver.
        self.target_log: list[tuple[float, np.ndarray]] = []
        #: monotonic times at which the watchdog made the arm hold where it was.
        self.hold_log: list[float] = []

    def read(self, name: str) -> str:
        with self.lock:
            if name == "$AXIS_ACT":
                return kvp.format_e6axis(kvp.joints_to_axes(self.q))
            if name == "PING":
                return "PONG"
            return self.vars.get(name, "")

    def write(self, name: str, value: str) -> bool:
        with self.lock:
            if name not in self.vars:
                return False
            self.vars[name] = value
            return True

    def step(self, now: float) -> None:
        """One interpolation cycle of the KRL loop and the arm."""
        with self.lock:
            try:
                seq = int(self.vars["DF_SEQ"])
            except ValueError:
                seq = self._last_seq
            if seq != self._last_seq:
                try:
                    new_target = kvp.axes_to_joints(kvp.parse_axes(self.vars["DF_TARGET"]))
                    self.target = np.clip(new_target, kinematics.Q_MIN, kinematics.Q_MAX)
                    self.target_log.append((now, self.target.copy()))
                except kvp.KvpProtocolError:
                    pass
                self._last_seq, self._last_seq_time = seq, now
                self.vars["DF_ACK"] = str(seq)
                self.seq_log.append((now, seq))
                self.holding = False
            elif now - self._last_seq_time > self.watchdog and not self.holding:
                self.target = self.q.copy()
                self.hold_log.append(now)
                self.holding = True
            self.q = track_first_order(self.q, self.target, self.period, self.tau,
                                       kinematics.V_MAX)

    def joints(self) -> np.ndarray:
        with self.lock:
            return self.q.copy()


class KvpServerEmulator:
    """TCP KukaVarProxy server on 127.0.0.1 backed by a :class:`SimulatedKrc`.

    Args:
        q0: initial joints [rad].
        port: TCP port (0 = any free port; read ``.port`` after :meth:`start`).
    """

    def __init__(self, q0: np.ndarray | None = None, port: int = 0, **krc_kwargs):
        q0 = np.deg2rad([0.0, 35.0, 0.0, -85.0, 0.0, 60.0, 0.0]) if q0 is None else q0
        self.krc = SimulatedKrc(q0, **krc_kwargs)
        self.faults = FaultSwitch(FAULTS)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((LOOPBACK, port))
        self.port = self._sock.getsockname()[1]
        self._stop = threading.Event()
        self._clients: list[socket.socket] = []
        self._clients_lock = threading.Lock()
        self.requests_served = 0
        self._rng = np.random.default_rng(0)

    def inject(self, kind: str, duration: float) -> None:
        self.faults.inject(kind, duration)
        if kind == "disconnect":
            self._drop_clients()

    def start(self) -> KvpServerEmulator:
        self._sock.listen(10)
        self._sock.settimeout(0.05)
        threading.Thread(target=self._accept_loop, daemon=True, name="kvp-accept").start()
        threading.Thread(target=self._krc_loop, daemon=True, name="kvp-krc").start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._drop_clients()
        self._sock.close()

    def _drop_clients(self) -> None:
        with self._clients_lock:
            for c in self._clients:
                with contextlib.suppress(OSError):
                    c.shutdown(socket.SHUT_RDWR)
                c.close()
            self._clients.clear()

    def _krc_loop(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            self.krc.step(time.monotonic())
            next_t += self.krc.period
            time.sleep(max(0.0, next_t - time.monotonic()))

    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, OSError):
                continue
            if self.faults.active("disconnect"):
                conn.close()
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._clients_lock:
                self._clients.append(conn)
            threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    @staticmethod
    def _recv_exact(conn: socket.socket, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            chunk = conn.recv(n - len(buf))
            if not chunk:
                raise ConnectionError("client closed")
            buf += chunk
        return buf

    def _serve(self, conn: socket.socket) -> None:
        conn.settimeout(30.0)  # the real server drops clients idle for 30 s
        try:
            while not self._stop.is_set():
                head = self._recv_exact(conn, 4)
                data = head + self._recv_exact(conn, kvp.message_length(head) - 4)
                req = kvp.decode_request(data)
                if self.faults.active("timeout"):
                    continue
                if self.faults.active("garbled"):
                    conn.sendall(self._rng.integers(0, 256, 11, dtype=np.uint8).tobytes())
                    continue
                if req.mode == kvp.MODE_READ:
                    value = "" if self.faults.active("empty") else self.krc.read(req.name)
                    conn.sendall(kvp.encode_reply(req.msg_id, req.mode, value, True))
                else:
                    ok = self.krc.write(req.name, req.value or "")
                    conn.sendall(kvp.encode_reply(req.msg_id, req.mode, req.value if ok else "",
                                                  ok))
                self.requests_served += 1
        except (OSError, ConnectionError, kvp.KvpProtocolError):
            pass
        finally:
            with self._clients_lock:
                if conn in self._clients:
                    self._clients.remove(conn)
            conn.close()
