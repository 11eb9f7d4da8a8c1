"""Property tests (hypothesis) of the Protocol 1.0 packet parser and the emulated servo: random bytes
never raise anything but PacketError, a packet with a wrong checksum is never accepted, every
packet accepted is what its bytes encode, a valid packet round-trips, and any well-formed packet
an emulated servo receives is answered (an error bit at worst), never an exception."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from server.robot.ax12 import protocol as ax
from server.robot.ax12.backend import FirstOrderBackend
from server.robot.ax12.emulated_servo import EmulatedServo

ids = st.integers(0, ax.BROADCAST_ID)
params = st.binary(max_size=253)
# Noise rich in headers: FF FF pairs and plausible lengths make the parser work, not just skip.
noisy = st.lists(st.sampled_from([b"\xff", b"\xff\xff", b"\x00", b"\x02", b"\x05"]) | st.binary(max_size=8)).map(
    b"".join
)
buffers = st.binary(max_size=300) | noisy


def _parse_or_error(buf: bytes | bytearray) -> tuple[ax.Packet | None, int, bool]:
    """parse's packet and consumed count, or (None, the bad packet's end, True) for PacketError."""
    try:
        pkt, consumed = ax.parse(buf)
    except ax.PacketError as e:
        return None, int(e.args[1]), True
    return pkt, consumed, False


@settings(max_examples=500, deadline=None)
@given(buffers)
def test_random_bytes_only_ever_raise_packet_error(buf: bytes) -> None:
    for b in (buf, bytearray(buf)):
        pkt, consumed, bad = _parse_or_error(b)
        assert 0 <= consumed <= len(buf)
        if bad:
            assert consumed >= 6  # the whole bad packet, so a stream parser moves past it
        if pkt is not None:
            # what was accepted is exactly what its bytes encode (its checksum holds)
            raw = ax.encode_instruction(pkt.servo_id, pkt.code, pkt.params)
            assert bytes(buf[consumed - len(raw) : consumed]) == raw


@settings(max_examples=300, deadline=None)
@given(buffers)
def test_a_stream_parser_always_moves_on(buf: bytes) -> None:
    """The loop the emulator and the driver run: parse, drop, until no packet is complete."""
    rest = bytearray(buf)
    for _ in range(len(buf) + 1):
        pkt, consumed, bad = _parse_or_error(rest)
        del rest[:consumed]
        if not bad and pkt is None:
            break
        assert consumed > 0
    else:
        raise AssertionError("the parser did not finish")
    assert len(rest) < 4 + 255  # what is left is at most one incomplete packet


@given(ids, st.integers(0, 255), params)
def test_a_valid_packet_round_trips(servo_id: int, code: int, p: bytes) -> None:
    raw = ax.encode_instruction(servo_id, code, p)
    assert ax.parse(raw) == (ax.Packet(servo_id, code, p), len(raw))
    # after noise without a header, and with more bytes behind it
    noise = bytes(b for b in p[:7] if b != 0xFF)
    pkt, end = ax.parse(noise + raw + b"\xff\xff\x01")
    assert pkt == ax.Packet(servo_id, code, p) and end == len(noise) + len(raw)


@given(ids, st.integers(0, 255), params, st.integers(1, 255))
def test_a_wrong_checksum_is_never_accepted(servo_id: int, code: int, p: bytes, delta: int) -> None:
    raw = bytearray(ax.encode_instruction(servo_id, code, p))
    raw[-1] = (raw[-1] + delta) & 0xFF
    pkt, consumed, bad = _parse_or_error(raw)
    assert bad and pkt is None and consumed == len(raw)


@given(ids, st.integers(0, 255), params.filter(bool), st.data())
def test_a_corrupted_parameter_byte_is_never_accepted(servo_id: int, code: int, p: bytes, data: st.DataObject) -> None:
    raw = bytearray(ax.encode_instruction(servo_id, code, p))
    i = data.draw(st.integers(5, len(raw) - 2), label="byte")
    raw[i] ^= data.draw(st.integers(1, 255), label="flip")
    pkt, _, bad = _parse_or_error(raw)
    assert bad and pkt is None


@settings(max_examples=400, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(sorted(ax.INSTRUCTIONS)) | st.integers(0, 255), params), max_size=12))
def test_an_emulated_servo_answers_every_well_formed_packet(packets: list[tuple[int, bytes]]) -> None:
    backend = FirstOrderBackend((1,))
    servo = EmulatedServo.power_on(1, backend, 0.0, baud=1_000_000)
    for k, (code, p) in enumerate(packets):
        now = 0.01 * (k + 1)
        servo.last_error = 0
        data = servo.execute(code, p, now)
        status = servo.status(data, code, now)
        if status is not None:
            pkt, _ = ax.parse(status)
            assert pkt is not None and pkt.servo_id == servo.servo_id
    assert len(servo.table) == ax.CONTROL_TABLE_SIZE
