"""One emulated AX-12A: its control table and what it does with each Protocol 1.0 instruction.

Each :class:`EmulatedServo` has the full AX-12A control table (EEPROM 0..23 and RAM 24..49,
defaults from the ROBOTIS e-manual), executes PING, READ, WRITE, REG_WRITE, ACTION and RESET (the
bus, ``server.robot.ax12.emulator``, splits SYNC_WRITE and broadcasts into per-servo writes and
actions), sets its error byte (input voltage, angle limit, overheating, range, checksum, overload,
instruction), honours Status Return Level (addr 16), Alarm Shutdown (addr 18: torque off on
overheating / overload) and the EEPROM lock (addr 47), and builds its status packet. The physics
behind the RAM area comes from a :class:`~server.robot.ax12.backend.ServoBackend`. Timing, the
line and fault injection are the bus's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from server.robot.ax12 import protocol as ax
from server.robot.ax12.backend import ServoBackend, ServoState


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
    backend: ServoBackend = field(repr=False, compare=False)
    present: bool = True  # False = vanished from the bus
    corrupt: int = 0  # replies still to send with a wrong checksum
    silent: int = 0  # packets still to ignore (-1 = forever)
    sticky_error: int = 0  # error bits forced into every status
    registered: bytes | None = None  # REG_WRITE params waiting for ACTION
    last_error: int = 0  # instruction-level error bits of the last packet
    replies: int = 0
    received: int = field(default=0)

    @classmethod
    def power_on(
        cls, key: int, backend: ServoBackend, now: float, *, baud: int, return_delay: int | None = None
    ) -> EmulatedServo:
        """A servo with the factory table for ID ``key`` at ``baud``, its goal at its present position."""
        table = default_control_table(key, baud)
        if return_delay is not None:
            table[ax.RETURN_DELAY_TIME] = return_delay
        s = cls(key=key, table=table, backend=backend)
        st = backend.state(key, now)
        table[ax.GOAL_POSITION : ax.GOAL_POSITION + 2] = ax.u16(st.position)  # goal = present at power-on
        s.refresh(now)
        return s

    @property
    def servo_id(self) -> int:
        return self.table[ax.ID]

    # -- on the line ----------------------------------------------------------------------------
    def hears(self, line_baud: int | None) -> bool:
        """Whether the servo hears a packet sent at ``line_baud`` (``None``: any baud)."""
        if not self.present:
            return False
        if line_baud is None:
            return True
        servo_baud = ax.baud_from_register(self.table[ax.BAUD_RATE])
        return abs(line_baud - servo_baud) / servo_baud < 0.03

    def swallowed(self) -> bool:
        """Whether an injected silence eats this packet (counting it down)."""
        if self.silent:
            if self.silent > 0:
                self.silent -= 1
            return True
        return False

    def status(self, data: bytes, inst: int | None, now: float) -> bytearray | None:
        """The status packet answering ``inst``, or ``None`` when Status Return Level says none."""
        level = self.table[ax.STATUS_RETURN_LEVEL]
        if not (inst == ax.PING or (inst == ax.READ and level >= 1) or level >= 2):
            return None
        error = self.refresh(now) | self.last_error | self.sticky_error
        pkt = bytearray(ax.encode_status(self.servo_id, error, data))
        if self.corrupt:
            self.corrupt -= 1
            pkt[-1] ^= 0x5A
        return pkt

    # -- instructions ---------------------------------------------------------------------------
    def execute(self, code: int, p: bytes, now: float) -> bytes:
        """Run one instruction addressed to this servo; returns the status parameters."""
        if code == ax.PING:
            return b""
        if code == ax.READ:
            if len(p) != 2:
                self.last_error |= ax.ERR_INSTRUCTION
                return b""
            addr, length = p
            if addr + length > ax.CONTROL_TABLE_SIZE or length == 0:
                self.last_error |= ax.ERR_RANGE
                return b""
            self.refresh(now)
            return bytes(self.table[addr : addr + length])
        if code == ax.WRITE:
            if len(p) < 2:
                self.last_error |= ax.ERR_INSTRUCTION
            else:
                self.write(p[0], p[1:], now)
            return b""
        if code == ax.REG_WRITE:
            if len(p) < 2:
                self.last_error |= ax.ERR_INSTRUCTION
            else:
                self.registered = bytes(p)
                self.table[ax.REGISTERED] = 1
            return b""
        if code == ax.ACTION:
            self.action(now)
            return b""
        if code == ax.RESET:
            self.reset(now)
            return b""
        self.last_error |= ax.ERR_INSTRUCTION
        return b""

    def action(self, now: float) -> None:
        """ACTION: carry out the write REG_WRITE registered."""
        if self.registered is None:
            self.last_error |= ax.ERR_INSTRUCTION
            return
        p, self.registered = self.registered, None
        self.table[ax.REGISTERED] = 0
        self.write(p[0], p[1:], now)

    def reset(self, now: float) -> None:
        """RESET: factory table (ID 1, 1 Mbps), goal at the present position, torque off."""
        st = self.backend.state(self.key, now)
        self.table[:] = default_control_table(1, 1_000_000)
        self.table[ax.GOAL_POSITION : ax.GOAL_POSITION + 2] = ax.u16(st.position)
        self.backend.set_torque(self.key, False, now)

    def write(self, addr: int, data: bytes, now: float) -> None:
        """WRITE ``data`` at ``addr``: range, lock and angle-limit checks, then tell the backend."""
        t = self.table
        end = addr + len(data)
        if end > ax.CONTROL_TABLE_SIZE or not data:
            self.last_error |= ax.ERR_RANGE
            return
        if t[ax.LOCK] and addr < ax.EEPROM_END:
            self.last_error |= ax.ERR_INSTRUCTION
            return
        new = bytearray(t)
        new[addr:end] = data
        for a in range(addr, end):
            if a in _READ_ONLY:
                self.last_error |= ax.ERR_RANGE
                return
        for a, top in _WORD_MAX.items():
            if addr <= a + 1 and a < end and ax.word(new, a) > top:
                self.last_error |= ax.ERR_RANGE
                return
        for a, top in _BYTE_MAX.items():
            if addr <= a < end and new[a] > top:
                self.last_error |= ax.ERR_RANGE
                return
        touches = lambda a, n=1: addr < a + n and a < end  # noqa: E731
        if touches(ax.GOAL_POSITION, 2):
            goal = ax.word(new, ax.GOAL_POSITION)
            cw, ccw = ax.word(new, ax.CW_ANGLE_LIMIT), ax.word(new, ax.CCW_ANGLE_LIMIT)
            if (cw or ccw) and not cw <= goal <= ccw:
                self.last_error |= ax.ERR_ANGLE_LIMIT
                new[ax.GOAL_POSITION : ax.GOAL_POSITION + 2] = t[ax.GOAL_POSITION : ax.GOAL_POSITION + 2]
        t[:] = new
        if touches(ax.TORQUE_ENABLE):
            self.backend.set_torque(self.key, bool(t[ax.TORQUE_ENABLE]), now)
        if touches(ax.GOAL_POSITION, 2) or touches(ax.MOVING_SPEED, 2):
            if touches(ax.GOAL_POSITION, 2) and not t[ax.TORQUE_ENABLE]:
                t[ax.TORQUE_ENABLE] = 1  # AX-12A: writing a goal position turns torque on
                self.backend.set_torque(self.key, True, now)
            self.backend.set_goal(self.key, ax.word(t, ax.GOAL_POSITION), ax.word(t, ax.MOVING_SPEED), now)
        self.refresh(now)

    # -- the RAM area ---------------------------------------------------------------------------
    def _conditions(self, st: ServoState) -> int:
        t = self.table
        bits = 0
        if not t[ax.MIN_VOLTAGE_LIMIT] <= st.voltage_dv <= t[ax.MAX_VOLTAGE_LIMIT]:
            bits |= ax.ERR_VOLTAGE
        if st.temperature_c > t[ax.TEMPERATURE_LIMIT]:
            bits |= ax.ERR_OVERHEATING
        if st.overloaded:
            bits |= ax.ERR_OVERLOAD
        return bits

    def refresh(self, now: float) -> int:
        """Copy the backend's state into the RAM area; apply Alarm Shutdown. Returns condition bits."""
        st = self.backend.state(self.key, now)
        t = self.table
        t[36:38] = ax.u16(max(0, min(1023, st.position)))
        t[38:40] = ax.u16(ax.encode_load(st.speed))
        t[40:42] = ax.u16(ax.encode_load(st.load))
        t[ax.PRESENT_VOLTAGE] = max(0, min(255, st.voltage_dv))
        t[ax.PRESENT_TEMPERATURE] = max(0, min(255, st.temperature_c))
        t[ax.MOVING] = int(abs(st.position - ax.word(t, ax.GOAL_POSITION)) > t[ax.CW_COMPLIANCE_MARGIN])
        bits = self._conditions(st) | (self.sticky_error & (ax.ERR_VOLTAGE | ax.ERR_OVERHEATING | ax.ERR_OVERLOAD))
        if bits & t[ax.ALARM_SHUTDOWN] and t[ax.TORQUE_ENABLE]:
            t[ax.TORQUE_ENABLE] = 0
            self.backend.set_torque(self.key, False, now)
        return bits
