"""A bus of emulated AX-12A servos on a pseudo-terminal, speaking Dynamixel Protocol 1.0.

``BusEmulator`` opens a pty (``os.openpty``) and serves its slave side, ``/dev/pts/N``, as a servo
bus: the real driver (``server.robot.ax12.bus``), the ROBOTIS ``dynamixel_sdk`` or any serial tool
opens that device exactly as it would open ``/dev/ttyUSB0``. The bus parses the packets, hands
each to the servos that hear it (:class:`~server.robot.ax12.emulated_servo.EmulatedServo`: the
control table and what a servo does with each instruction), splits SYNC_WRITE and broadcast ACTION
into per-servo writes, answers a packet with a wrong checksum with the checksum error bit, and
writes the status packets back. A servo whose baud register (addr 4) differs from the line's hears
nothing. Replies are delayed by the time the bytes take on the wire at the servo's baud rate
(10 bits a byte) plus the Return Delay Time (addr 5, 2 us units), so a benchmark over the emulator
is not faster than the real bus would allow.

The physics behind the control table is pluggable through
:class:`~server.robot.ax12.backend.ServoBackend`; the default is
:class:`~server.robot.ax12.backend.FirstOrderBackend`.

Fault injection, for tests and for trying the supervisor's fault handling:
``corrupt_next(id, n)`` (reply with a wrong checksum), ``silence(id, n)`` (no answer),
``set_error_bits(id, bits)`` (sticky error bits in every status), ``vanish(id)`` / ``reappear(id)``
(the servo drops off the bus mid-run, e.g. a broken cable).
"""

from __future__ import annotations

import contextlib
import os
import select
import termios
import threading
import time
import tty
from collections.abc import Iterable

from server.robot.ax12 import protocol as ax
from server.robot.ax12.backend import PHANTOMX_IDS, FirstOrderBackend, ServoBackend
from server.robot.ax12.emulated_servo import EmulatedServo

_BITS_PER_BYTE = 10  # start + 8 data + stop


class BusEmulator:
    """AX-12A servos on a pty. ``device`` is the ``/dev/pts/N`` path to open as the bus."""

    def __init__(
        self,
        ids: Iterable[int] = PHANTOMX_IDS,
        *,
        baud: int = 1_000_000,
        backend: ServoBackend | None = None,
        return_delay: int | None = None,
        byte_timing: bool = True,
        check_line_baud: bool = True,
    ):
        ids = tuple(ids)
        self.baud = baud
        self.backend: ServoBackend = backend if backend is not None else FirstOrderBackend(ids)
        self.byte_timing = byte_timing
        self.check_line_baud = check_line_baud
        self.servos: list[EmulatedServo] = []
        now = time.monotonic()
        for sid in ids:
            self.servos.append(EmulatedServo.power_on(sid, self.backend, now, baud=baud, return_delay=return_delay))
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.device = os.ttyname(self._slave)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.packets = 0
        self.bad_packets = 0

    # -- life cycle ---------------------------------------------------------------------------
    def start(self) -> BusEmulator:
        self._thread = threading.Thread(target=self._serve, name="ax12-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> BusEmulator:
        return self.start() if self._thread is None else self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- fault injection and inspection ---------------------------------------------------------
    def servo(self, servo_id: int) -> EmulatedServo:
        """The servo currently answering to ``servo_id`` (present or vanished)."""
        with self._lock:
            for s in self.servos:
                if s.servo_id == servo_id:
                    return s
        raise KeyError(f"no emulated servo with id {servo_id}")

    def corrupt_next(self, servo_id: int, n: int = 1) -> None:
        """The next ``n`` status packets of the servo carry a wrong checksum."""
        with self._lock:
            self.servo(servo_id).corrupt = n

    def silence(self, servo_id: int, n: int = 1) -> None:
        """The servo ignores its next ``n`` packets (``-1``: until ``reappear``)."""
        with self._lock:
            self.servo(servo_id).silent = n

    def set_error_bits(self, servo_id: int, bits: int) -> None:
        """Force error bits (``ax.ERR_*``) into every status of the servo; 0 clears."""
        with self._lock:
            self.servo(servo_id).sticky_error = bits & 0x7F

    def vanish(self, servo_id: int) -> None:
        """The servo drops off the bus (cable pulled): it hears and answers nothing."""
        with self._lock:
            self.servo(servo_id).present = False

    def reappear(self, servo_id: int) -> None:
        with self._lock:
            s = self.servo(servo_id)
            s.present, s.silent = True, 0

    def read_table(self, servo_id: int, address: int, length: int = 1) -> int:
        """A register of the emulated control table (little endian for 2 bytes)."""
        with self._lock:
            s = self.servo(servo_id)
            s.refresh(time.monotonic())
            raw = s.table[address : address + length]
            return raw[0] if length == 1 else ax.word(raw)

    # -- the bus ------------------------------------------------------------------------------
    def _serve(self) -> None:
        buf = bytearray()
        while not self._stop.is_set():
            try:
                r, _, _ = select.select([self._master], [], [], 0.05)
                if not r:
                    continue
                chunk = os.read(self._master, 4096)
            except OSError:
                # EIO while no one has the slave open: keep serving
                time.sleep(0.01)
                continue
            t_rx = time.monotonic()
            buf += chunk
            while buf:
                try:
                    pkt, consumed = ax.parse(buf)
                except ax.PacketError as e:
                    end = e.args[1]
                    bad = bytes(buf[:end])
                    del buf[:end]
                    self.bad_packets += 1
                    self._checksum_error(bad, t_rx)
                    continue
                del buf[:consumed]
                if pkt is None:
                    break
                self.packets += 1
                self._handle(pkt, t_rx)

    def _line_baud(self) -> int | None:
        """The baud rate the driver set on the tty, when termios names it."""
        try:
            speed = termios.tcgetattr(self._slave)[4]
        except termios.error:
            return None
        for name in (
            "B9600",
            "B19200",
            "B38400",
            "B57600",
            "B115200",
            "B230400",
            "B460800",
            "B500000",
            "B576000",
            "B921600",
            "B1000000",
            "B2000000",
            "B3000000",
            "B4000000",
        ):
            if getattr(termios, name, None) == speed:
                return int(name[1:])
        return None

    def _listeners(self, servo_id: int) -> list[EmulatedServo]:
        line = self._line_baud() if self.check_line_baud else None
        return [s for s in self.servos if (servo_id == ax.BROADCAST_ID or s.servo_id == servo_id) and s.hears(line)]

    def _checksum_error(self, raw: bytes, t_rx: float) -> None:
        """An instruction with a wrong checksum: the addressed servo answers with the checksum bit."""
        j = raw.find(ax.HEADER)
        if j < 0 or len(raw) - j < 6:
            return
        servo_id, inst = raw[j + 2], raw[j + 4]
        with self._lock:
            for s in self._listeners(servo_id):
                if servo_id == ax.BROADCAST_ID or s.swallowed():
                    continue
                s.last_error = ax.ERR_CHECKSUM
                self._reply(s, b"", len(raw), t_rx, inst)

    def _handle(self, pkt: ax.Packet, t_rx: float) -> None:
        n_in = len(pkt.params) + 6
        with self._lock:
            if pkt.code == ax.SYNC_WRITE and pkt.servo_id == ax.BROADCAST_ID:
                self._sync_write(pkt.params, t_rx)
                return
            if pkt.code == ax.ACTION and pkt.servo_id == ax.BROADCAST_ID:
                for s in self._listeners(ax.BROADCAST_ID):
                    s.action(t_rx)
                return
            for s in self._listeners(pkt.servo_id):
                if s.swallowed():
                    continue
                s.received += 1
                s.last_error = 0
                data = s.execute(pkt.code, pkt.params, t_rx)
                if pkt.servo_id != ax.BROADCAST_ID:
                    self._reply(s, data, n_in, t_rx, pkt.code)

    def _sync_write(self, p: bytes, now: float) -> None:
        if len(p) < 2:
            return
        addr, length = p[0], p[1]
        line = self._line_baud() if self.check_line_baud else None
        for i in range(2, len(p) - length, length + 1):
            sid, data = p[i], p[i + 1 : i + 1 + length]
            for s in self.servos:
                if s.servo_id == sid and s.hears(line) and not s.swallowed():
                    s.received += 1
                    s.last_error = 0
                    s.write(addr, data, now)

    def _reply(self, s: EmulatedServo, data: bytes, n_in: int, t_rx: float, inst: int | None) -> None:
        """Send the servo's status, after the time the packets take on the wire plus its return delay."""
        pkt = s.status(data, inst, time.monotonic())
        if pkt is None:
            return
        if self.byte_timing:
            baud = ax.baud_from_register(s.table[ax.BAUD_RATE])
            wire = (n_in + len(pkt)) * _BITS_PER_BYTE / baud + 2e-6 * s.table[ax.RETURN_DELAY_TIME]
            delay = t_rx + wire - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        try:
            os.write(self._master, bytes(pkt))
            s.replies += 1
        except OSError:
            pass
