"""Protocol 1.0 packets against the worked examples of the ROBOTIS AX-12 manual."""

import pytest

from server.robot.ax12 import protocol as ax


def h(s: str) -> bytes:
    return bytes.fromhex(s)


# (what the manual's example does, the packet our encoder must produce, byte for byte)
MANUAL_EXAMPLES = [
    ("WRITE: broadcast, set ID to 1", ax.write(ax.BROADCAST_ID, ax.ID, [1]), "FF FF FE 04 03 03 01 F6"),
    ("READ: internal temperature of ID 1", ax.read(1, ax.PRESENT_TEMPERATURE, 1), "FF FF 01 04 02 2B 01 CC"),
    ("status: temperature 32 degC", ax.encode_status(1, 0, [0x20]), "FF FF 01 03 00 20 DB"),
    ("PING ID 1", ax.ping(1), "FF FF 01 02 01 FB"),
    ("status of the ping, no error", ax.encode_status(1, 0), "FF FF 01 02 00 FC"),
    ("RESET ID 0", ax.reset(0), "FF FF 00 02 06 F7"),
    (
        "REG_WRITE goal position 500 to ID 1",
        ax.reg_write(1, ax.GOAL_POSITION, ax.u16(500)),
        "FF FF 01 05 04 1E F4 01 E2",
    ),
    ("ACTION (broadcast)", ax.action(), "FF FF FE 02 05 FA"),
    (
        "SYNC_WRITE position and speed of IDs 0..3",
        ax.sync_write(
            ax.GOAL_POSITION,
            4,
            {
                0: ax.u16(0x010) + ax.u16(0x150),
                1: ax.u16(0x220) + ax.u16(0x360),
                2: ax.u16(0x030) + ax.u16(0x170),
                3: ax.u16(0x220) + ax.u16(0x380),
            },
        ),
        "FF FF FE 18 83 1E 04 00 10 00 50 01 01 20 02 60 03 02 30 00 70 01 03 20 02 80 03 12",
    ),
]


@pytest.mark.parametrize("what,packet,expected", MANUAL_EXAMPLES, ids=[e[0] for e in MANUAL_EXAMPLES])
def test_encoder_reproduces_manual_examples(what, packet, expected):
    assert packet == h(expected)


def test_checksum_is_inverted_low_byte_of_sum():
    # 0x01 + 0x04 + 0x02 + 0x2B + 0x01 = 0x33 -> ~0x33 = 0xCC
    assert ax.checksum(h("01 04 02 2B 01")) == 0xCC
    # sum overflowing a byte: only the low byte counts
    assert ax.checksum(h("01 05 04 1E F4 01")) == 0xE2


def test_parse_status_with_noise_before_header():
    buf = h("00 13 FF") + h("FF FF 01 03 00 20 DB") + h("FF")
    pkt, consumed = ax.parse(buf)
    assert pkt == ax.Packet(1, 0, b"\x20")
    assert consumed == 3 + 7


def test_parse_incomplete_waits_and_keeps_header():
    buf = h("FF FF 01 03 00")
    pkt, consumed = ax.parse(buf)
    assert pkt is None and consumed == 0  # keep everything: the rest is still coming
    pkt, consumed = ax.parse(h("12 34 FF"))
    assert pkt is None and consumed == 2  # noise dropped, the trailing FF kept


def test_parse_rejects_bad_checksum_and_says_how_far_to_skip():
    bad = h("FF FF 01 03 00 20 DC")
    with pytest.raises(ax.PacketError) as e:
        ax.parse(bad + h("FF FF 01 02 00 FC"))
    assert e.value.args[1] == len(bad)
    pkt, _ = ax.parse((bad + h("FF FF 01 02 00 FC"))[e.value.args[1] :])
    assert pkt == ax.Packet(1, 0, b"")


def test_parse_slides_over_triple_ff():
    pkt, consumed = ax.parse(h("FF FF FF 01 02 00 FC"))
    assert pkt == ax.Packet(1, 0, b"") and consumed == 7


def test_error_bits_decode_by_name():
    assert ax.decode_errors(0) == ()
    assert ax.decode_errors(0x24) == ("overheating", "overload")
    assert ax.decode_errors(0x7F) == (
        "input_voltage",
        "angle_limit",
        "overheating",
        "range",
        "checksum",
        "overload",
        "instruction",
    )


def test_load_sign_bit_10_is_cw():
    assert ax.decode_load(0x0200) == 512  # CCW
    assert ax.decode_load(0x0600) == -512  # bit 10 set: CW
    for v in (-1023, -1, 0, 1, 700, 1023):
        assert ax.decode_load(ax.encode_load(v)) == v


def test_baud_register():
    assert ax.baud_from_register(1) == 1_000_000
    assert ax.register_from_baud(1_000_000) == 1
    assert ax.register_from_baud(57_600) == 34  # manual table: 34 -> 57142 bps


def test_sync_write_rejects_wrong_data_length():
    with pytest.raises(ValueError):
        ax.sync_write(ax.GOAL_POSITION, 2, {1: b"\x00"})
