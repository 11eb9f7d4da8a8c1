"""The real robot's servo bus: 18 AX-12A on Dynamixel Protocol 1.0 over a serial port (pyserial).

Packet code: our own (``server.robot.ax12.protocol``), not the ROBOTIS ``dynamixel_sdk``. The SDK
(4.1.0, notes/apis.md §4) works on P1.0 for ping/read/write/sync write, but it does not serve a
control loop: its PortHandler opens the port with ``timeout=0`` and busy-polls, its packet timeout
is fixed to ``tx time + 2 x 16 ms + 2 ms`` (a missing servo costs 34 ms whatever the real latency
timer is), it is not thread-safe (``COMM_PORT_BUSY``), its P1.0 bulk read raises TypeError, and it
folds "no answer", "corrupt answer" and error bytes into result codes we would have to re-decode.
Our codec is ~150 lines, pure, and unit-tested against the manual's example packets; the SDK is
still used in the tests as an independent check of the emulator. pyserial opens and configures the
port; reads wait in ``select`` on its file descriptor against one deadline per status packet.

One thread at a time owns the port: every transaction (instruction out, status in) runs under
the bus lock, so calls from several threads serialise and never interleave on the wire.

Per gait tick the runtime calls
 * ``sync_write_goals`` - one SYNC_WRITE (broadcast, no reply) of the goal positions of all
   servos, and
 * ``read_present(ids)`` - one READ of present position, speed and load (addr 36, 6 bytes) per
   requested servo, since AX has neither sync read nor bulk read; every ``status_every``-th call
   one of them, round robin, is read 8 bytes deep to include voltage and temperature.

Goals and readings are in *gait ticks* (512 = the joint's neutral angle, positive = the gait's
positive direction); the per-joint calibration (``BusSettings.neutral_ticks``, ``direction``)
maps them to raw servo ticks: ``raw = neutral + direction x (gait - 512)``.

Faults. Every status packet's error byte is decoded (input voltage, angle limit, overheating,
range, checksum, overload, instruction). A read that times out or arrives corrupt is repeated
up to ``retries`` times; a servo that stays silent for ``fault_after_misses`` reads, or that reports
overload, overheating or input voltage, gets a latched :class:`ServoFault` (which servo, what
error, since when). :meth:`AX12Bus.health` returns a :class:`BusHealth` whose ``action`` tells
the runtime what to do:

 * ``"ok"``: walk;
 * ``"stand"``: one leg has a faulted servo - stop walking, stand on the remaining legs and keep
   torque (an AX-12A that is not commanded holds its last goal, so doing nothing also holds);
 * ``"torque_off"``: faults on ``torque_off_legs`` or more legs, an input-voltage fault (battery)
   or the port itself lost - lower the body and call ``set_torque(False)``.

``on_fault(health)`` is called (in the thread that was talking to the bus, outside the lock)
whenever a new fault appears; faults stay latched until ``clear_faults()``, so a flaky servo
never lets the robot resume walking by itself. A silent servo is then asked again only every
``probe_interval_s`` without retries, so one dead servo does not slow every tick by its timeouts.
"""

from __future__ import annotations

import logging
import os
import select
import termios
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import serial

from server.config.settings import BusSettings
from server.robot.ax12 import protocol as ax
from server.robot.interfaces import ServoBus, ServoBusError, ServoReading

log = logging.getLogger(__name__)

CENTER_TICK = 512  # AX-12A: 0..1023 over 300 deg, 512 = the middle
_BITS_PER_BYTE = 10
#: Error bits that are a servo's state (it is unwell), not a complaint about one instruction.
FAULT_BITS = ax.ERR_VOLTAGE | ax.ERR_OVERHEATING | ax.ERR_OVERLOAD
#: The leg (gait order LF, LM, LR, RF, RM, RR) of each standard PhantomX servo ID.
_LEG_OF_ID = {
    i: leg
    for leg, ids in enumerate(((1, 3, 5), (13, 15, 17), (7, 9, 11), (2, 4, 6), (14, 16, 18), (8, 10, 12)))
    for i in ids
}


class NoAnswer(ServoBusError):
    """No (complete) status packet within the timeout."""


class BadPacket(ServoBusError):
    """A status packet with a wrong checksum or from the wrong servo."""


@dataclass(frozen=True, slots=True)
class Status:
    """A servo's answer: its error byte and data."""

    servo_id: int
    error: int
    data: bytes

    @property
    def errors(self) -> tuple[str, ...]:
        return ax.decode_errors(self.error)


@dataclass(frozen=True, slots=True)
class LatencyCheck:
    """The FTDI latency timer of a serial device (None when the device has none, e.g. a pty)."""

    device: str
    path: str | None
    value_ms: int | None
    expected_ms: int

    @property
    def ok(self) -> bool:
        return self.value_ms is None or self.value_ms <= self.expected_ms

    @property
    def message(self) -> str:
        if self.value_ms is None:
            return f"{self.device}: no FTDI latency timer (not a USB serial adapter): nothing to check"
        if self.ok:
            return f"{self.device}: FTDI latency timer {self.value_ms} ms: ok"
        tty = Path(self.path or "").parent.name
        return (
            f"{self.device}: FTDI latency timer is {self.value_ms} ms (expected {self.expected_ms} ms): every status "
            f"packet waits up to {self.value_ms} ms in the adapter, so feedback runs at a fraction of its rate. "
            f"Fix: echo {self.expected_ms} | sudo tee {self.path}  (permanent: a udev rule, see docs/real-robot.md; "
            f"or `setserial /dev/{tty} low_latency`)"
        )


def check_latency_timer(
    device: str, expected_ms: int = 1, sysfs: str | Path = "/sys/bus/usb-serial/devices"
) -> LatencyCheck:
    """Read /sys/bus/usb-serial/devices/<tty>/latency_timer of ``device`` (symlinks resolved)."""
    tty = os.path.basename(os.path.realpath(device))
    path = Path(sysfs) / tty / "latency_timer"
    try:
        value = int(path.read_text().strip())
    except (OSError, ValueError):
        return LatencyCheck(device, None, None, expected_ms)
    return LatencyCheck(device, str(path), value, expected_ms)


class AX12Port:
    """Protocol 1.0 transactions on one serial port: instruction out, status in. No policy.

    Thread-safe: a lock serialises transactions. ``extra_timeout_s`` is added to each wait
    (the driver adds the latency timer when it is larger than expected).
    """

    def __init__(
        self,
        device: str,
        baud: int = 1_000_000,
        *,
        timeout_s: float = 0.006,
        retries: int = 2,
        extra_timeout_s: float = 0.0,
    ):
        self.device = device
        self.baud = baud
        self.timeout_s = timeout_s
        self.retries = retries
        self.extra_timeout_s = extra_timeout_s
        self.lock = threading.RLock()
        try:
            self._ser = serial.Serial(device, baudrate=baud, timeout=0, write_timeout=1.0, exclusive=True)
        except serial.SerialException as e:
            raise ServoBusError(f"{device}: cannot open the servo bus: {e}") from None
        self._fd = self._ser.fileno()
        self._srl: dict[int, int] = {}
        self.transactions = 0
        self.timeouts = 0
        self.corrupt = 0

    def close(self) -> None:
        with self.lock:
            if self._ser.is_open:
                self._ser.close()

    def wire_time(self, n_bytes: int) -> float:
        return n_bytes * _BITS_PER_BYTE / self.baud

    # -- one transaction ------------------------------------------------------------------------
    def _send(self, packet: bytes) -> None:
        try:
            self._ser.reset_input_buffer()  # a late answer to an earlier packet must not be taken for this one
            self._ser.write(packet)
        except (serial.SerialException, OSError, termios.error) as e:
            raise ServoBusError(f"{self.device}: servo bus write failed: {e}", error="port") from None

    def _receive(self, servo_id: int, sent: bytes, n_reply: int, timeout: float) -> Status:
        deadline = time.monotonic() + self.wire_time(len(sent) + n_reply) + timeout
        buf = bytearray()
        while True:
            try:
                pkt, consumed = ax.parse(buf)
            except ax.PacketError:
                self.corrupt += 1
                raise BadPacket(
                    f"servo {servo_id}: status packet with a wrong checksum", servo_id, "bad_packet"
                ) from None
            if pkt is not None:
                raw = bytes(buf[:consumed])
                del buf[:consumed]
                if raw.endswith(sent):
                    continue  # our own instruction echoed by a half-duplex adapter
                if pkt.servo_id != servo_id:
                    continue  # a stray answer of another servo
                return Status(pkt.servo_id, pkt.code, pkt.params)
            del buf[:consumed]
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.timeouts += 1
                raise NoAnswer(f"servo {servo_id}: no answer within {timeout * 1e3:.1f} ms", servo_id, "no_answer")
            try:
                r, _, _ = select.select([self._fd], [], [], remaining)
                if r:
                    chunk = os.read(self._fd, 256)
                    if not chunk:
                        raise OSError("device disconnected")
                    buf += chunk
            except OSError as e:
                raise ServoBusError(f"{self.device}: servo bus read failed: {e}", error="port") from None

    def transact(
        self, servo_id: int, packet: bytes, n_data: int, *, retries: int | None = None, timeout_s: float | None = None
    ) -> Status:
        """Send ``packet`` and return the servo's status (``n_data`` parameter bytes expected).

        Repeats after no answer, a corrupt status or a status with the checksum bit (the servo got
        our packet corrupt), up to ``retries`` times; then raises NoAnswer or BadPacket.
        """
        tries = 1 + (self.retries if retries is None else retries)
        timeout = (self.timeout_s if timeout_s is None else timeout_s) + self.extra_timeout_s
        last: ServoBusError | None = None
        with self.lock:
            for _ in range(tries):
                self.transactions += 1
                self._send(packet)
                try:
                    st = self._receive(servo_id, packet, 6 + n_data, timeout)
                except (NoAnswer, BadPacket) as e:
                    last = e
                    continue
                if st.error & ax.ERR_CHECKSUM:
                    last = BadPacket(f"servo {servo_id}: it received a corrupt instruction", servo_id, "checksum")
                    continue
                if len(st.data) != n_data and not st.error:
                    last = BadPacket(
                        f"servo {servo_id}: {len(st.data)} data bytes, expected {n_data}", servo_id, "bad_packet"
                    )
                    continue
                return st
        assert last is not None
        raise last

    def send(self, packet: bytes) -> None:
        """Send a packet that gets no answer (broadcast, or status return level below 2)."""
        with self.lock:
            self.transactions += 1
            self._send(packet)

    # -- instructions -----------------------------------------------------------------------------
    def ping(self, servo_id: int, *, retries: int | None = None, timeout_s: float | None = None) -> Status | None:
        try:
            return self.transact(servo_id, ax.ping(servo_id), 0, retries=retries, timeout_s=timeout_s)
        except NoAnswer:
            return None

    def read(self, servo_id: int, address: int, length: int, **kw) -> Status:
        return self.transact(servo_id, ax.read(servo_id, address, length), length, **kw)

    def read_byte(self, servo_id: int, address: int) -> int:
        st = self.read(servo_id, address, 1)
        if not st.data:
            raise ServoBusError(
                f"servo {servo_id}: read of addr {address} refused: {', '.join(st.errors)}",
                servo_id,
                ",".join(st.errors),
            )
        return st.data[0]

    def read_word(self, servo_id: int, address: int) -> int:
        st = self.read(servo_id, address, 2)
        if len(st.data) != 2:
            raise ServoBusError(
                f"servo {servo_id}: read of addr {address} refused: {', '.join(st.errors)}",
                servo_id,
                ",".join(st.errors),
            )
        return ax.word(st.data)

    def status_return_level(self, servo_id: int) -> int:
        """The servo's Status Return Level (addr 16), read once and cached."""
        if servo_id not in self._srl:
            self._srl[servo_id] = self.read_byte(servo_id, ax.STATUS_RETURN_LEVEL)
        return self._srl[servo_id]

    def write(self, servo_id: int, address: int, data: bytes, *, reply: bool | None = None) -> Status | None:
        """WRITE; with ``reply`` it waits for the status and raises on an error byte.

        ``reply`` None: wait only if the servo's status return level is 2 (it answers writes).
        """
        pkt = ax.write(servo_id, address, data)
        if reply is None:
            reply = servo_id != ax.BROADCAST_ID and self.status_return_level(servo_id) >= 2
        if address <= ax.STATUS_RETURN_LEVEL < address + len(data) or address <= ax.ID < address + len(data):
            # The servo answers under its new ID / new level, if at all: do not wait for it.
            self._srl.pop(servo_id, None)
            with self.lock:
                self.send(pkt)
                time.sleep(self.wire_time(len(pkt) + 6) + 0.002)
                self._ser.reset_input_buffer()
            return None
        if not reply:
            self.send(pkt)
            return None
        st = self.transact(servo_id, pkt, 0)
        bad = st.error & ~FAULT_BITS
        if bad:
            raise ServoBusError(
                f"servo {servo_id}: write of addr {address} refused: {', '.join(ax.decode_errors(bad))}",
                servo_id,
                ",".join(ax.decode_errors(bad)),
            )
        return st

    def sync_write(self, address: int, length: int, data: Mapping[int, bytes]) -> None:
        if data:
            self.send(ax.sync_write(address, length, data))

    def scan(self, ids: Sequence[int] = range(ax.MAX_ID + 1), *, timeout_s: float | None = None) -> dict[int, int]:
        """Ping each ID once (no retries): {id: model number} of the servos that answered."""
        found: dict[int, int] = {}
        for sid in ids:
            st = self.ping(sid, retries=1, timeout_s=timeout_s)
            if st is None:
                continue
            try:
                found[sid] = self.read_word(sid, ax.MODEL_NUMBER)
            except ServoBusError:
                found[sid] = -1  # answers pings, but reads are off (status return level 0)
        return found


@dataclass(frozen=True, slots=True)
class ServoFault:
    """A latched fault of one servo (``servo_id`` None: the port itself)."""

    servo_id: int | None
    error: str  # no_answer, bad_packet, overload, overheating, input_voltage, port
    since: float  # clock time it was first seen
    last: float  # clock time it was last seen
    count: int
    active: bool  # still failing at the last attempt (False: recovered, still latched)
    message: str


@dataclass(frozen=True, slots=True)
class ServoStatus:
    """The last voltage and temperature read from a servo, and its last error byte."""

    servo_id: int
    voltage_v: float | None
    temperature_c: int | None
    errors: tuple[str, ...]
    t: float


@dataclass(frozen=True, slots=True)
class BusHealth:
    """What the runtime polls: the safe action and the faults behind it."""

    action: str  # "ok" | "stand" | "torque_off"
    faults: tuple[ServoFault, ...]
    warnings: tuple[str, ...]
    since: float | None  # clock time the action became what it is (None when ok)

    @property
    def ok(self) -> bool:
        return self.action == "ok"

    def as_dict(self) -> dict:
        return {
            "action": self.action,
            "since": self.since,
            "faults": [
                {
                    "servo_id": f.servo_id,
                    "error": f.error,
                    "since": f.since,
                    "last": f.last,
                    "count": f.count,
                    "active": f.active,
                    "message": f.message,
                }
                for f in self.faults
            ],
            "warnings": list(self.warnings),
        }


_SEVERITY = {"ok": 0, "stand": 1, "torque_off": 2}


class AX12Bus(ServoBus):
    """The ServoBus of the real PhantomX: AX-12A servos on one serial port."""

    def __init__(
        self,
        device: str,
        settings: BusSettings | None = None,
        *,
        center_tick: int = CENTER_TICK,
        clock: Callable[[], float] = time.monotonic,
        on_fault: Callable[[BusHealth], None] | None = None,
        configure: bool | None = None,
    ):
        self.settings = s = settings or BusSettings()
        if any(d not in (-1, 1) for d in s.direction):
            raise ValueError(f"bus.direction: each entry must be +1 or -1, got {list(s.direction)}")
        if len(set(s.servo_ids)) != len(s.servo_ids):
            raise ValueError(f"bus.servo_ids: duplicate IDs in {list(s.servo_ids)}")
        self.clock = clock
        self.on_fault = on_fault
        self.center = center_tick
        self._ids = tuple(s.servo_ids)
        self._cal = {sid: (s.neutral_ticks[j], s.direction[j]) for j, sid in enumerate(s.servo_ids)}
        self._leg = {sid: j // 3 for j, sid in enumerate(s.servo_ids)}
        self.latency = check_latency_timer(device, s.latency_timer_ms)
        extra = 0.0
        self._warnings: list[str] = []
        if not self.latency.ok:
            log.warning(self.latency.message)
            self._warnings.append(self.latency.message)
            extra = 2e-3 * (self.latency.value_ms or 0)  # answers wait in the adapter: do not call them lost
        self.port = AX12Port(device, s.baud, timeout_s=s.timeout_s, retries=s.retries, extra_timeout_s=extra)
        self._faults: dict[tuple[int | None, str], ServoFault] = {}
        self._misses: dict[int, int] = dict.fromkeys(self._ids, 0)
        self._last_probe: dict[int, float] = {}
        self._status: dict[int, ServoStatus] = {}
        self._rr = 0
        self._calls = 0
        self._action_since: float | None = None
        self._action = "ok"
        self._notified: frozenset = frozenset()
        self._flock = threading.Lock()
        self.missing_at_start: tuple[int, ...] = ()
        if s.configure_servos if configure is None else configure:
            self.configure()

    @classmethod
    def from_settings(cls, settings, device: str | None = None, **kw) -> AX12Bus:
        """From the whole ``Settings`` (bus section + the servo centre tick)."""
        dev = device or settings.bus.port
        if not dev:
            raise ValueError("bus.port: no serial device given (--serial DEV or HEXROAD_BUS__PORT)")
        return cls(dev, settings.bus, center_tick=settings.servo.center_tick, **kw)

    # -- set-up ---------------------------------------------------------------------------------
    def configure(self) -> None:
        """Ping every servo; set Return Delay Time and Status Return Level where they differ."""
        s = self.settings
        rdt = s.return_delay_us // 2
        missing = []
        for sid in self._ids:
            if self.port.ping(sid) is None:
                missing.append(sid)
                self._fault(sid, "no_answer", f"servo {sid} did not answer the ping at start")
                self._misses[sid] = s.fault_after_misses
                continue
            try:
                if self.port.read_byte(sid, ax.RETURN_DELAY_TIME) != rdt:
                    self._write_eeprom(sid, ax.RETURN_DELAY_TIME, rdt)
                if self.port.read_byte(sid, ax.STATUS_RETURN_LEVEL) != s.status_return_level:
                    self._write_eeprom(sid, ax.STATUS_RETURN_LEVEL, s.status_return_level)
                    got = self.port.read_byte(sid, ax.STATUS_RETURN_LEVEL)
                    if got != s.status_return_level:
                        raise ServoBusError(f"servo {sid}: status return level stays {got}", sid, "configure")
            except ServoBusError as e:
                self._fault(sid, e.error or "configure", str(e))
        self.missing_at_start = tuple(missing)
        if missing:
            log.warning("servos %s did not answer on %s", missing, self.port.device)
        self._notify_if_new()

    def _write_eeprom(self, sid: int, address: int, value: int) -> None:
        # The answer to this write may follow the old or the new status return level: do not
        # wait for it, let it (if any) pass, and drop it.
        if address == ax.STATUS_RETURN_LEVEL:
            self.port.write(sid, address, bytes([value]))  # does not wait: see AX12Port.write
        else:
            self.port.write(sid, address, bytes([value]), reply=self.port.status_return_level(sid) >= 2)

    # -- calibration ------------------------------------------------------------------------------
    def to_raw(self, servo_id: int, gait_ticks: float) -> int:
        neutral, sign = self._cal.get(servo_id, (self.center, 1))
        return int(round(max(0, min(1023, neutral + sign * (gait_ticks - self.center)))))

    def from_raw(self, servo_id: int, raw: int) -> int:
        neutral, sign = self._cal.get(servo_id, (self.center, 1))
        return self.center + sign * (raw - neutral)

    # -- ServoBus ---------------------------------------------------------------------------------
    @property
    def servo_ids(self) -> tuple[int, ...]:
        return self._ids

    def sync_write_goals(self, goals: Mapping[int, int]) -> None:
        data = {sid: ax.u16(self.to_raw(sid, g)) for sid, g in goals.items()}
        try:
            self.port.sync_write(ax.GOAL_POSITION, 2, data)
        except ServoBusError as e:
            self._fault(None, "port", str(e))
            self._notify_if_new()
            raise

    def set_torque(self, enabled: bool, ids: Sequence[int] | None = None) -> None:
        ids = self._ids if ids is None else tuple(ids)
        try:
            self.port.sync_write(ax.TORQUE_ENABLE, 1, {sid: bytes([int(enabled)]) for sid in ids})
        except ServoBusError as e:
            self._fault(None, "port", str(e))
            self._notify_if_new()
            raise

    def read_present(self, ids: Sequence[int]) -> dict[int, ServoReading]:
        """One READ per servo; servos that do not answer are left out (and reported in ``health``).

        Raises ServoBusError only when the port itself fails.
        """
        s = self.settings
        ids = list(ids)
        self._calls += 1
        aux = None
        if ids and self._calls % s.status_every == 0:
            aux = ids[self._rr % len(ids)]
            self._rr += 1
        out: dict[int, ServoReading] = {}
        for sid in ids:
            now = self.clock()
            silent = self._misses.get(sid, 0) >= s.fault_after_misses
            if silent:
                if now - self._last_probe.get(sid, -1e9) < s.probe_interval_s:
                    continue
                self._last_probe[sid] = now
            n = 8 if sid == aux else 6
            try:
                st = self.port.read(sid, ax.PRESENT_POSITION, n, retries=0 if silent else None)
            except (NoAnswer, BadPacket) as e:
                self._miss(sid, e)
                continue
            except ServoBusError as e:
                self._fault(None, "port", str(e))
                self._notify_if_new()
                raise
            self._answered(sid, st)
            if len(st.data) < 6:
                continue
            raw_pos, raw_load = ax.word(st.data, 0), ax.decode_load(ax.word(st.data, 4))
            _, sign = self._cal.get(sid, (self.center, 1))
            out[sid] = ServoReading(sid, self.from_raw(sid, raw_pos), sign * raw_load, now)
            if n == 8:
                self._status[sid] = ServoStatus(sid, st.data[6] / 10.0, st.data[7], st.errors, now)
        self._notify_if_new()
        return out

    def close(self) -> None:
        self.port.close()

    # -- health -----------------------------------------------------------------------------------
    def _miss(self, sid: int, e: ServoBusError) -> None:
        self._misses[sid] = self._misses.get(sid, 0) + 1
        if self._misses[sid] >= self.settings.fault_after_misses:
            self._fault(sid, e.error or "no_answer", str(e))

    def _answered(self, sid: int, st: Status) -> None:
        self._misses[sid] = 0
        now = self.clock()
        present = set(ax.decode_errors(st.error & FAULT_BITS))
        with self._flock:
            for key, f in list(self._faults.items()):
                if key[0] == sid and f.active and key[1] not in present:
                    self._faults[key] = replace(f, active=False)  # recovered; stays latched
        for bit, name in ax.ERROR_BITS:
            if st.error & bit & FAULT_BITS:
                self._fault(sid, name, f"servo {sid} reports {name}")
        if st.error & ~FAULT_BITS:
            names = ", ".join(ax.decode_errors(st.error & ~FAULT_BITS))
            log.debug("servo %d: error byte %s", sid, names)
        prev = self._status.get(sid)
        self._status[sid] = ServoStatus(
            sid, prev.voltage_v if prev else None, prev.temperature_c if prev else None, st.errors, now
        )

    def _fault(self, sid: int | None, error: str, message: str) -> None:
        now = self.clock()
        with self._flock:
            key = (sid, error)
            f = self._faults.get(key)
            if f is None:
                self._faults[key] = ServoFault(sid, error, now, now, 1, True, message)
                log.error("bus fault: %s", message)
            else:
                self._faults[key] = replace(f, last=now, count=f.count + 1, active=True, message=message)

    def _decide(self) -> str:
        faults = list(self._faults.values())
        if not faults:
            return "ok"
        if any(f.servo_id is None or f.error == "input_voltage" for f in faults):
            return "torque_off"
        # (every servo_id is set here: a fault without one returned above)
        legs = {self._leg.get(i, _LEG_OF_ID.get(i, -1)) for f in faults if (i := f.servo_id) is not None}
        silent = {f.servo_id for f in faults if f.error == "no_answer" and f.active}
        if len(legs) >= self.settings.torque_off_legs or silent >= set(self._ids):
            return "torque_off"
        return "stand"

    def _notify_if_new(self) -> None:
        with self._flock:
            action = self._decide()
            seen = frozenset(self._faults)
            changed = seen != self._notified
            self._notified = seen
            if _SEVERITY[action] > _SEVERITY[self._action] or action == "ok":
                if action != self._action:
                    self._action_since = None if action == "ok" else self.clock()
                self._action = action
        if changed and self.on_fault is not None and action != "ok":
            self.on_fault(self.health())

    def health(self) -> BusHealth:
        """The safe action (``ok`` / ``stand`` / ``torque_off``), the latched faults and warnings."""
        with self._flock:
            faults = tuple(sorted(self._faults.values(), key=lambda f: (f.since, f.servo_id or 0)))
            return BusHealth(self._action, faults, tuple(self._warnings), self._action_since)

    def clear_faults(self) -> None:
        """Forget the latched faults (after the operator fixed the cause); silent servos are re-probed."""
        with self._flock:
            self._faults.clear()
            self._action, self._action_since = "ok", None
            self._notified = frozenset()
        self._misses = dict.fromkeys(self._ids, 0)
        self._last_probe.clear()

    def servo_status(self) -> dict[int, ServoStatus]:
        """Last voltage/temperature and error byte per servo."""
        return dict(self._status)
