"""Dynamixel Protocol 1.0 packets for the AX-12A: pure encode / decode / checksum, no I/O.

Packet layout (ROBOTIS AX-12 manual, "Communication Protocol")::

    instruction:  FF FF ID LEN INST P1 .. PN CHK     LEN = N + 2
    status:       FF FF ID LEN ERR  P1 .. PN CHK     LEN = N + 2
    CHK = ~(ID + LEN + INST|ERR + P1 + .. + PN) & 0xFF

Both the driver (``server.robot.ax12.bus``) and the bus emulator (``server.robot.ax12.emulator``)
use these functions, and the unit tests check them against the manual's worked examples.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
MAX_ID = 253  # 0..253 are servo IDs; 254 is broadcast

# Instructions (AX-12 manual, "Instruction Set").
PING = 0x01
READ = 0x02
WRITE = 0x03
REG_WRITE = 0x04
ACTION = 0x05
RESET = 0x06
SYNC_WRITE = 0x83
INSTRUCTIONS = {PING, READ, WRITE, REG_WRITE, ACTION, RESET, SYNC_WRITE}

# Control table (AX-12A e-manual; anchors.md §3.2). EEPROM 0..23, RAM 24..49.
MODEL_NUMBER = 0  # 2 bytes, AX-12A = 12
FIRMWARE_VERSION = 2
ID = 3
BAUD_RATE = 4  # baud = 2_000_000 / (value + 1); 1 = 1 Mbps
RETURN_DELAY_TIME = 5  # 2 us units; default 250 = 500 us
CW_ANGLE_LIMIT = 6  # 2 bytes
CCW_ANGLE_LIMIT = 8  # 2 bytes
TEMPERATURE_LIMIT = 11  # deg C
MIN_VOLTAGE_LIMIT = 12  # 0.1 V
MAX_VOLTAGE_LIMIT = 13  # 0.1 V
MAX_TORQUE = 14  # 2 bytes
STATUS_RETURN_LEVEL = 16  # 0 = ping only, 1 = ping + read, 2 = all
ALARM_LED = 17
ALARM_SHUTDOWN = 18
TORQUE_ENABLE = 24
LED = 25
CW_COMPLIANCE_MARGIN = 26
CCW_COMPLIANCE_MARGIN = 27
CW_COMPLIANCE_SLOPE = 28
CCW_COMPLIANCE_SLOPE = 29
GOAL_POSITION = 30  # 2 bytes, 0..1023
MOVING_SPEED = 32  # 2 bytes, 0 = max speed
TORQUE_LIMIT = 34  # 2 bytes
PRESENT_POSITION = 36  # 2 bytes
PRESENT_SPEED = 38  # 2 bytes
PRESENT_LOAD = 40  # 2 bytes, bit 10 = direction
PRESENT_VOLTAGE = 42  # 0.1 V
PRESENT_TEMPERATURE = 43  # deg C
REGISTERED = 44
MOVING = 46
LOCK = 47
PUNCH = 48  # 2 bytes
CONTROL_TABLE_SIZE = 50
EEPROM_END = 24  # addresses below are EEPROM (locked by LOCK = 1)

AX12A_MODEL = 12

# Error byte bits of a status packet (AX-12 manual, "Status Packet").
ERROR_BITS: tuple[tuple[int, str], ...] = (
    (0x01, "input_voltage"),
    (0x02, "angle_limit"),
    (0x04, "overheating"),
    (0x08, "range"),
    (0x10, "checksum"),
    (0x20, "overload"),
    (0x40, "instruction"),
)
ERR_VOLTAGE, ERR_ANGLE_LIMIT, ERR_OVERHEATING, ERR_RANGE, ERR_CHECKSUM, ERR_OVERLOAD, ERR_INSTRUCTION = (
    b for b, _ in ERROR_BITS
)

#: Baud rates the AX-12A register 4 can select that a PC adapter can usually produce.
STANDARD_BAUDS: tuple[int, ...] = (1_000_000, 500_000, 400_000, 250_000, 200_000, 117_647, 57_142, 19_230, 9_615)


class PacketError(ValueError):
    """Bytes that are not a valid Protocol 1.0 packet (bad header, length or checksum)."""


@dataclass(frozen=True, slots=True)
class Packet:
    """A decoded packet: ``code`` is the instruction (instruction packet) or error byte (status)."""

    servo_id: int
    code: int
    params: bytes


def checksum(body: bytes | bytearray) -> int:
    """~(ID + LEN + INST/ERR + params) & 0xFF over the bytes after the FF FF header."""
    return (~sum(body)) & 0xFF


def _packet(servo_id: int, code: int, params: bytes | bytearray | list[int]) -> bytes:
    params = bytes(params)
    if not 0 <= servo_id <= BROADCAST_ID:
        raise ValueError(f"servo id {servo_id} outside 0..254")
    if len(params) > 253:
        raise ValueError("too many parameters for one packet")
    body = bytes([servo_id, len(params) + 2, code]) + params
    return HEADER + body + bytes([checksum(body)])


def encode_instruction(servo_id: int, instruction: int, params: bytes | bytearray | list[int] = b"") -> bytes:
    """An instruction packet."""
    return _packet(servo_id, instruction, params)


def encode_status(servo_id: int, error: int, params: bytes | bytearray | list[int] = b"") -> bytes:
    """A status packet (what a servo answers)."""
    return _packet(servo_id, error & 0x7F, params)


def ping(servo_id: int) -> bytes:
    return encode_instruction(servo_id, PING)


def read(servo_id: int, address: int, length: int) -> bytes:
    return encode_instruction(servo_id, READ, [address, length])


def write(servo_id: int, address: int, data: bytes | bytearray | list[int]) -> bytes:
    return encode_instruction(servo_id, WRITE, bytes([address]) + bytes(data))


def reg_write(servo_id: int, address: int, data: bytes | bytearray | list[int]) -> bytes:
    return encode_instruction(servo_id, REG_WRITE, bytes([address]) + bytes(data))


def action() -> bytes:
    return encode_instruction(BROADCAST_ID, ACTION)


def reset(servo_id: int) -> bytes:
    return encode_instruction(servo_id, RESET)


def sync_write(address: int, length: int, data: Mapping[int, bytes | bytearray | list[int]]) -> bytes:
    """One broadcast SYNC_WRITE of ``length`` bytes at ``address`` to every servo in ``data``."""
    params = bytearray([address, length])
    for sid, d in data.items():
        d = bytes(d)
        if len(d) != length:
            raise ValueError(f"servo {sid}: {len(d)} data bytes, expected {length}")
        params.append(sid)
        params += d
    return encode_instruction(BROADCAST_ID, SYNC_WRITE, params)


def u16(value: int) -> bytes:
    """Little-endian 2 bytes (the control table's word order: low byte first)."""
    if not 0 <= value <= 0xFFFF:
        raise ValueError(f"{value} does not fit two bytes")
    return bytes([value & 0xFF, value >> 8])


def word(data: bytes | bytearray, offset: int = 0) -> int:
    return data[offset] | (data[offset + 1] << 8)


def decode_load(raw: int) -> int:
    """Present load / speed word -> signed value: bits 0-9 magnitude, bit 10 set = CW (negative)."""
    magnitude = raw & 0x3FF
    return -magnitude if raw & 0x400 else magnitude


def encode_load(value: int) -> int:
    """Signed load (positive = CCW) -> the control-table word."""
    magnitude = min(abs(int(value)), 0x3FF)
    return magnitude | (0x400 if value < 0 else 0)


def decode_errors(error: int) -> tuple[str, ...]:
    """Names of the bits set in a status error byte, e.g. 0x24 -> ("overheating", "overload")."""
    return tuple(name for bit, name in ERROR_BITS if error & bit)


def baud_from_register(value: int) -> float:
    """AX-12A baud-rate register (addr 4) -> bit/s: 2 Mbps / (value + 1)."""
    return 2_000_000 / (value + 1)


def register_from_baud(baud: int) -> int:
    """bit/s -> the AX-12A baud-rate register value (nearest)."""
    return max(0, min(254, round(2_000_000 / baud) - 1))


def parse(buffer: bytes | bytearray) -> tuple[Packet | None, int]:
    """Find the first complete packet in ``buffer``.

    Returns ``(packet, consumed)``: ``packet`` is None when no complete packet is there yet, and
    ``consumed`` is how many leading bytes the caller may drop (noise before a header, or a whole
    packet). Raises PacketError (with ``consumed`` in ``args[1]``) for a complete packet whose
    checksum is wrong, so a stream parser can skip it and resynchronise.
    """
    n = len(buffer)
    i = 0
    while True:
        j = buffer.find(HEADER, i)
        if j < 0:
            # keep a trailing FF: it may be the first byte of a header
            return None, (n - 1 if n and buffer[-1] == 0xFF else n)
        # FF FF FF ID ...: a third FF is not an ID (0xFF is not valid), slide by one
        if j + 2 < n and buffer[j + 2] == 0xFF:
            i = j + 1
            continue
        if j + 4 > n:
            return None, j
        servo_id, length = buffer[j + 2], buffer[j + 3]
        if length < 2:
            i = j + 1  # not a plausible packet: resynchronise on the next header
            continue
        end = j + 4 + length  # index after CHK
        if end > n:
            return None, j
        body = bytes(buffer[j + 2 : end - 1])
        if checksum(body) != buffer[end - 1]:
            raise PacketError(f"checksum mismatch in packet from/to id {servo_id}", end)
        return Packet(servo_id, body[2], body[3:]), end
