"""A bus of emulated AX-12A servos on a pseudo-terminal, speaking Dynamixel Protocol 1.0.

``BusEmulator`` opens a pty (``os.openpty``) and serves its slave side, ``/dev/pts/N``, as a servo
bus: the real driver (``server.robot.ax12.bus``), the ROBOTIS ``dynamixel_sdk`` or any serial tool
opens that device exactly as it would open ``/dev/ttyUSB0``. Each servo has the full AX-12A control
table (EEPROM 0..23 and RAM 24..49, defaults from the ROBOTIS e-manual), answers PING, READ,
WRITE, REG_WRITE, ACTION, RESET and SYNC_WRITE, sets its error byte (input voltage, angle limit,
overheating, range, checksum, overload, instruction), honours Status Return Level (addr 16), Return
Delay Time (addr 5, 2 us units), Alarm Shutdown (addr 18: torque off on overheating / overload),
the EEPROM lock (addr 47) and its baud register (addr 4: a servo whose baud differs from the line's
hears nothing). Replies are delayed by the time the bytes take on the wire at the servo's baud rate
(10 bits a byte) plus the return delay, so a benchmark over the emulator is not faster than the
real bus would allow.

The physics behind the control table is pluggable through :class:`ServoBackend`. The default,
:class:`FirstOrderBackend`, moves each servo to its goal with a first-order lag capped at the AX-12A
no-load speed; the simulator implements the same protocol to serve the simulated robot's servos.

Fault injection, for tests and for trying the supervisor's fault handling:
``corrupt_next(id, n)`` (reply with a wrong checksum), ``silence(id, n)`` (no answer),
``set_error_bits(id, bits)`` (sticky error bits in every status), ``vanish(id)`` / ``reappear(id)``
(the servo drops off the bus mid-run, e.g. a broken cable).
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import termios
import threading
import time
import tty
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from server.robot.ax12 import protocol as ax

#: The PhantomX Mark II servo IDs (coxa/femur/tibia): LF 1/3/5, RF 2/4/6, LR 7/9/11, RR 8/10/12,
#: LM 13/15/17, RM 14/16/18.
PHANTOMX_IDS: tuple[int, ...] = tuple(range(1, 19))

_BITS_PER_BYTE = 10  # start + 8 data + stop
_NO_LOAD_TICKS_S = 59.0 / 60.0 * 360.0 / (300.0 / 1024.0)  # 59 rpm -> ~1208 ticks/s
_SPEED_UNIT_RPM = 0.111  # moving / present speed register unit [rpm]


@dataclass(slots=True)
class ServoState:
    """What a backend reports for one servo; the emulator puts it into the control table."""

    position: int  # present position [ticks] 0..1023
    speed: int = 0  # present speed, signed, register units (0.111 rpm), positive = CCW
    load: int = 0  # present load, signed -1023..1023, positive = CCW
    voltage_dv: int = 111  # present voltage [0.1 V]
    temperature_c: int = 35  # present temperature [deg C]
    overloaded: bool = False  # the servo's own overload detection tripped


@runtime_checkable
class ServoBackend(Protocol):
    """The physics behind the emulated control tables.

    ``key`` identifies a physical servo: the ID it had when the emulator was created. It stays
    the same when the bus re-IDs the servo (``hexroad servo set-id``), so a backend can map keys to
    joints once. The emulator calls these from its own thread, one call at a time, whenever a
    packet needs them (a READ calls ``state`` just before answering); ``now`` is
    ``time.monotonic()`` seconds, which a backend that steps itself (the simulator) may ignore.
    """

    def set_goal(self, key: int, goal_ticks: int, moving_speed: int, now: float) -> None:
        """New goal position [ticks 0..1023] and moving speed [register units, 0 = maximum]."""

    def set_torque(self, key: int, enabled: bool, now: float) -> None:
        """Torque enable (addr 24) changed; with torque off the joint is free."""

    def state(self, key: int, now: float) -> ServoState:
        """Present position, speed, load, voltage and temperature of the servo."""


class FirstOrderBackend:
    """Default physics: each joint follows its goal with a first-order lag.

    dp/dt = (goal - p) / tau, capped at the moving speed (AX-12A no-load 59 rpm when 0); load is
    proportional to the position error plus an injectable external load; torque off freezes the
    joint where it is (``move_by_hand`` moves it, as a person would during calibration).
    """

    def __init__(
        self,
        keys: Iterable[int] = PHANTOMX_IDS,
        *,
        tau_s: float = 0.03,
        start_ticks: int = 512,
        load_per_tick: float = 8.0,
        voltage_dv: int = 111,
        temperature_c: int = 35,
    ):
        self.tau_s = tau_s
        self.load_per_tick = load_per_tick
        self._pos = {k: float(start_ticks) for k in keys}
        self._goal = dict(self._pos)
        self._vmax = dict.fromkeys(self._pos, _NO_LOAD_TICKS_S)
        self._torque = dict.fromkeys(self._pos, False)
        self._t = dict.fromkeys(self._pos)
        self._speed = dict.fromkeys(self._pos, 0.0)
        self.external_load = dict.fromkeys(self._pos, 0)
        self.voltage_dv = dict.fromkeys(self._pos, voltage_dv)
        self.temperature_c = dict.fromkeys(self._pos, temperature_c)
        self.overloaded = dict.fromkeys(self._pos, False)
        self._lock = threading.Lock()

    def _advance(self, key: int, now: float) -> None:
        t0 = self._t[key]
        self._t[key] = now
        if t0 is None or not self._torque[key]:
            self._speed[key] = 0.0
            return
        dt = max(0.0, now - t0)
        n = min(200, max(1, math.ceil(dt / 0.005)))  # sub-steps: the speed cap binds within a step
        h = dt / n
        decay = 1.0 - math.exp(-h / self.tau_s)
        cap = self._vmax[key] * h
        step = 0.0
        for _ in range(n):
            step = max(-cap, min(cap, (self._goal[key] - self._pos[key]) * decay))
            self._pos[key] += step
        self._speed[key] = step / h if h > 0 else 0.0

    def set_goal(self, key: int, goal_ticks: int, moving_speed: int, now: float) -> None:
        with self._lock:
            self._advance(key, now)
            self._goal[key] = float(goal_ticks)
            rpm = moving_speed * _SPEED_UNIT_RPM if moving_speed else 59.0
            self._vmax[key] = min(rpm, 59.0) / 60.0 * 360.0 / (300.0 / 1024.0)

    def set_torque(self, key: int, enabled: bool, now: float) -> None:
        with self._lock:
            self._advance(key, now)
            self._torque[key] = enabled

    def state(self, key: int, now: float) -> ServoState:
        with self._lock:
            self._advance(key, now)
            p = self._pos[key]
            err = p - self._goal[key] if self._torque[key] else 0.0
            load = int(max(-1023, min(1023, -err * self.load_per_tick + self.external_load[key])))
            speed = int(round(self._speed[key] * (300.0 / 1024.0) / 360.0 * 60.0 / _SPEED_UNIT_RPM))
            return ServoState(
                position=int(round(max(0.0, min(1023.0, p)))),
                speed=max(-1023, min(1023, speed)),
                load=load,
                voltage_dv=self.voltage_dv[key],
                temperature_c=self.temperature_c[key],
                overloaded=self.overloaded[key],
            )

    def move_by_hand(self, key: int, ticks: float) -> None:
        """Put a joint at ``ticks`` (with torque off this is where it stays)."""
        with self._lock:
            self._pos[key] = float(ticks)
            if not self._torque[key]:
                self._goal[key] = float(ticks)

    def goal(self, key: int) -> float:
        with self._lock:
            return self._goal[key]


def default_control_table(servo_id: int = 1, baud: int = 1_000_000) -> bytearray:
    """The AX-12A control table at power-on with factory settings (ROBOTIS e-manual)."""
    t = bytearray(ax.CONTROL_TABLE_SIZE)
    t[0:2] = ax.u16(ax.AX12A_MODEL)
    t[ax.FIRMWARE_VERSION] = 24
    t[ax.ID] = servo_id
    t[ax.BAUD_RATE] = ax.register_from_baud(baud)
    t[ax.RETURN_DELAY_TIME] = 250
    t[6:8] = ax.u16(0)
    t[8:10] = ax.u16(1023)
    t[ax.TEMPERATURE_LIMIT] = 70
    t[ax.MIN_VOLTAGE_LIMIT] = 60
    t[ax.MAX_VOLTAGE_LIMIT] = 140
    t[14:16] = ax.u16(1023)
    t[ax.STATUS_RETURN_LEVEL] = 2
    t[ax.ALARM_LED] = 0x24
    t[ax.ALARM_SHUTDOWN] = 0x24
    t[ax.CW_COMPLIANCE_MARGIN] = 1
    t[ax.CCW_COMPLIANCE_MARGIN] = 1
    t[ax.CW_COMPLIANCE_SLOPE] = 32
    t[ax.CCW_COMPLIANCE_SLOPE] = 32
    t[34:36] = ax.u16(1023)  # torque limit = max torque at power-on
    t[48:50] = ax.u16(32)
    return t


# Bytes a WRITE may not change, and the largest value of the registers the manual bounds.
_READ_ONLY = {0, 1, 2, 10} | set(range(19, 24)) | set(range(36, 47))
_WORD_MAX = {6: 1023, 8: 1023, 14: 1023, 30: 1023, 32: 1023, 34: 1023, 48: 1023}
_BYTE_MAX = {3: 253, 5: 254, 11: 150, 12: 250, 13: 250, 16: 2, 17: 127, 18: 127, 24: 1, 25: 1, 47: 1}


@dataclass
class EmulatedServo:
    key: int  # the ID at creation: the backend's name for this servo
    table: bytearray
    present: bool = True  # False = vanished from the bus
    corrupt: int = 0  # replies still to send with a wrong checksum
    silent: int = 0  # packets still to ignore (-1 = forever)
    sticky_error: int = 0  # error bits forced into every status
    registered: bytes | None = None  # REG_WRITE params waiting for ACTION
    last_error: int = 0  # instruction-level error bits of the last packet
    replies: int = 0
    received: int = field(default=0)

    @property
    def servo_id(self) -> int:
        return self.table[ax.ID]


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
            table = default_control_table(sid, baud)
            if return_delay is not None:
                table[ax.RETURN_DELAY_TIME] = return_delay
            s = EmulatedServo(key=sid, table=table)
            st = self.backend.state(sid, now)
            table[ax.GOAL_POSITION : ax.GOAL_POSITION + 2] = ax.u16(st.position)  # goal = present at power-on
            self._refresh(s, now)
            self.servos.append(s)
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
            self._refresh(s, time.monotonic())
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

    def _hears(self, s: EmulatedServo, line: int | None) -> bool:
        if not s.present:
            return False
        if line is None or not self.check_line_baud:
            return True
        servo_baud = ax.baud_from_register(s.table[ax.BAUD_RATE])
        return abs(line - servo_baud) / servo_baud < 0.03

    def _listeners(self, servo_id: int) -> list[EmulatedServo]:
        line = self._line_baud()
        return [
            s for s in self.servos if (servo_id == ax.BROADCAST_ID or s.servo_id == servo_id) and self._hears(s, line)
        ]

    def _checksum_error(self, raw: bytes, t_rx: float) -> None:
        """An instruction with a wrong checksum: the addressed servo answers with the checksum bit."""
        j = raw.find(ax.HEADER)
        if j < 0 or len(raw) - j < 6:
            return
        servo_id, inst = raw[j + 2], raw[j + 4]
        with self._lock:
            for s in self._listeners(servo_id):
                if servo_id == ax.BROADCAST_ID or self._swallowed(s):
                    continue
                s.last_error = ax.ERR_CHECKSUM
                self._reply(s, b"", len(raw), t_rx, inst)

    def _swallowed(self, s: EmulatedServo) -> bool:
        if s.silent:
            if s.silent > 0:
                s.silent -= 1
            return True
        return False

    def _handle(self, pkt: ax.Packet, t_rx: float) -> None:
        n_in = len(pkt.params) + 6
        with self._lock:
            if pkt.code == ax.SYNC_WRITE and pkt.servo_id == ax.BROADCAST_ID:
                self._sync_write(pkt.params, t_rx)
                return
            if pkt.code == ax.ACTION and pkt.servo_id == ax.BROADCAST_ID:
                for s in self._listeners(ax.BROADCAST_ID):
                    self._action(s, t_rx)
                return
            for s in self._listeners(pkt.servo_id):
                if self._swallowed(s):
                    continue
                s.received += 1
                s.last_error = 0
                data = self._execute(s, pkt, t_rx)
                if pkt.servo_id != ax.BROADCAST_ID:
                    self._reply(s, data, n_in, t_rx, pkt.code)

    def _execute(self, s: EmulatedServo, pkt: ax.Packet, now: float) -> bytes:
        p = pkt.params
        if pkt.code == ax.PING:
            return b""
        if pkt.code == ax.READ:
            if len(p) != 2:
                s.last_error |= ax.ERR_INSTRUCTION
                return b""
            addr, length = p
            if addr + length > ax.CONTROL_TABLE_SIZE or length == 0:
                s.last_error |= ax.ERR_RANGE
                return b""
            self._refresh(s, now)
            return bytes(s.table[addr : addr + length])
        if pkt.code == ax.WRITE:
            if len(p) < 2:
                s.last_error |= ax.ERR_INSTRUCTION
            else:
                self._write(s, p[0], p[1:], now)
            return b""
        if pkt.code == ax.REG_WRITE:
            if len(p) < 2:
                s.last_error |= ax.ERR_INSTRUCTION
            else:
                s.registered = bytes(p)
                s.table[ax.REGISTERED] = 1
            return b""
        if pkt.code == ax.ACTION:
            self._action(s, now)
            return b""
        if pkt.code == ax.RESET:
            self._reset(s, now)
            return b""
        s.last_error |= ax.ERR_INSTRUCTION
        return b""

    def _action(self, s: EmulatedServo, now: float) -> None:
        if s.registered is None:
            s.last_error |= ax.ERR_INSTRUCTION
            return
        p, s.registered = s.registered, None
        s.table[ax.REGISTERED] = 0
        self._write(s, p[0], p[1:], now)

    def _reset(self, s: EmulatedServo, now: float) -> None:
        st = self.backend.state(s.key, now)
        s.table[:] = default_control_table(1, 1_000_000)  # factory reset: ID 1, 1 Mbps
        s.table[ax.GOAL_POSITION : ax.GOAL_POSITION + 2] = ax.u16(st.position)
        self.backend.set_torque(s.key, False, now)

    def _sync_write(self, p: bytes, now: float) -> None:
        if len(p) < 2:
            return
        addr, length = p[0], p[1]
        line = self._line_baud()
        for i in range(2, len(p) - length, length + 1):
            sid, data = p[i], p[i + 1 : i + 1 + length]
            for s in self.servos:
                if s.servo_id == sid and self._hears(s, line) and not self._swallowed(s):
                    s.received += 1
                    s.last_error = 0
                    self._write(s, addr, data, now)

    def _write(self, s: EmulatedServo, addr: int, data: bytes, now: float) -> None:
        t = s.table
        end = addr + len(data)
        if end > ax.CONTROL_TABLE_SIZE or not data:
            s.last_error |= ax.ERR_RANGE
            return
        if t[ax.LOCK] and addr < ax.EEPROM_END:
            s.last_error |= ax.ERR_INSTRUCTION
            return
        new = bytearray(t)
        new[addr:end] = data
        for a in range(addr, end):
            if a in _READ_ONLY:
                s.last_error |= ax.ERR_RANGE
                return
        for a, top in _WORD_MAX.items():
            if addr <= a + 1 and a < end and ax.word(new, a) > top:
                s.last_error |= ax.ERR_RANGE
                return
        for a, top in _BYTE_MAX.items():
            if addr <= a < end and new[a] > top:
                s.last_error |= ax.ERR_RANGE
                return
        touches = lambda a, n=1: addr < a + n and a < end  # noqa: E731
        if touches(ax.GOAL_POSITION, 2):
            goal = ax.word(new, ax.GOAL_POSITION)
            cw, ccw = ax.word(new, ax.CW_ANGLE_LIMIT), ax.word(new, ax.CCW_ANGLE_LIMIT)
            if (cw or ccw) and not cw <= goal <= ccw:
                s.last_error |= ax.ERR_ANGLE_LIMIT
                new[ax.GOAL_POSITION : ax.GOAL_POSITION + 2] = t[ax.GOAL_POSITION : ax.GOAL_POSITION + 2]
        t[:] = new
        if touches(ax.TORQUE_ENABLE):
            self.backend.set_torque(s.key, bool(t[ax.TORQUE_ENABLE]), now)
        if touches(ax.GOAL_POSITION, 2) or touches(ax.MOVING_SPEED, 2):
            if touches(ax.GOAL_POSITION, 2) and not t[ax.TORQUE_ENABLE]:
                t[ax.TORQUE_ENABLE] = 1  # AX-12A: writing a goal position turns torque on
                self.backend.set_torque(s.key, True, now)
            self.backend.set_goal(s.key, ax.word(t, ax.GOAL_POSITION), ax.word(t, ax.MOVING_SPEED), now)
        self._refresh(s, now)

    def _conditions(self, s: EmulatedServo, st: ServoState) -> int:
        t = s.table
        bits = 0
        if not t[ax.MIN_VOLTAGE_LIMIT] <= st.voltage_dv <= t[ax.MAX_VOLTAGE_LIMIT]:
            bits |= ax.ERR_VOLTAGE
        if st.temperature_c > t[ax.TEMPERATURE_LIMIT]:
            bits |= ax.ERR_OVERHEATING
        if st.overloaded:
            bits |= ax.ERR_OVERLOAD
        return bits

    def _refresh(self, s: EmulatedServo, now: float) -> int:
        """Copy the backend's state into the RAM area; apply Alarm Shutdown. Returns condition bits."""
        st = self.backend.state(s.key, now)
        t = s.table
        t[36:38] = ax.u16(max(0, min(1023, st.position)))
        t[38:40] = ax.u16(ax.encode_load(st.speed))
        t[40:42] = ax.u16(ax.encode_load(st.load))
        t[ax.PRESENT_VOLTAGE] = max(0, min(255, st.voltage_dv))
        t[ax.PRESENT_TEMPERATURE] = max(0, min(255, st.temperature_c))
        t[ax.MOVING] = int(abs(st.position - ax.word(t, ax.GOAL_POSITION)) > t[ax.CW_COMPLIANCE_MARGIN])
        bits = self._conditions(s, st) | (s.sticky_error & (ax.ERR_VOLTAGE | ax.ERR_OVERHEATING | ax.ERR_OVERLOAD))
        if bits & t[ax.ALARM_SHUTDOWN] and t[ax.TORQUE_ENABLE]:
            t[ax.TORQUE_ENABLE] = 0
            self.backend.set_torque(s.key, False, now)
        return bits

    def _reply(self, s: EmulatedServo, data: bytes, n_in: int, t_rx: float, inst: int | None) -> None:
        level = s.table[ax.STATUS_RETURN_LEVEL]
        if not (inst == ax.PING or (inst == ax.READ and level >= 1) or level >= 2):
            return
        now = time.monotonic()
        error = self._refresh(s, now) | s.last_error | s.sticky_error
        pkt = bytearray(ax.encode_status(s.servo_id, error, data))
        if s.corrupt:
            s.corrupt -= 1
            pkt[-1] ^= 0x5A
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
