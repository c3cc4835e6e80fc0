"""The CRC-checked frame splitter of the PX4 link and the fast HIL_ACTUATOR_CONTROLS decoder (no sockets)."""

from __future__ import annotations

import random

from pymavlink.dialects.v20 import common as mavlink2

from bridges.mavlink.codec import actuator_controls_from_mavlink, actuator_controls_from_payload, new_link
from bridges.px4.frames import FrameSplitter


def _frames(rng: random.Random, n: int) -> list[bytes]:
    """A mix of MAVLink 2 and 1 frames of the messages this link carries (and some it ignores)."""
    link = new_link(1, 1)
    out = []
    for i in range(n):
        kind = rng.randrange(5)
        if kind == 0:
            controls = [rng.uniform(0, 1) for _ in range(16)] if i % 3 else [0.0] * 16  # zeros: truncated
            m = mavlink2.MAVLink_hil_actuator_controls_message(i * 4000, controls, 129 if i % 3 else 0, 1)
        elif kind == 1:
            m = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)
        elif kind == 2:
            m = mavlink2.MAVLink_command_long_message(0, 0, 511, 0, 115, 5000, 0, 0, 0, 0, 0)
        elif kind == 3:
            m = mavlink2.MAVLink_encapsulated_data_message(i, [rng.randrange(256) for _ in range(253)])
        else:
            m = mavlink2.MAVLink_system_time_message(i, i)
        out.append(m.pack(link, force_mavlink1=(i % 7 == 0 and kind != 3)))
    return out


def _split(stream: bytes, chunk: int) -> tuple[list, FrameSplitter]:
    sp = FrameSplitter()
    got = []
    for k in range(0, len(stream), chunk):
        sp.feed(stream[k : k + chunk])
        while (f := sp.next_frame()) is not None:
            got.append(f)
    return got, sp


def test_clean_stream_in_any_chunking_gives_every_frame():
    rng = random.Random(1)
    frames = _frames(rng, 300)
    stream = b"".join(frames)
    for chunk in (1, 7, 93, 4096):
        got, sp = _split(stream, chunk)
        assert [f.raw for f in got] == frames
        assert sp.stats.garbage_bytes == 0 and sp.stats.bad_crc == 0 and sp.pending() == 0


def test_garbage_bad_crc_and_unknown_ids_are_counted_and_skipped():
    rng = random.Random(2)
    frames = _frames(rng, 200)
    parts = []
    n_bad = n_unknown = 0
    for f in frames:
        r = rng.randrange(4)
        if r == 0:
            parts.append(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40))))
        elif r == 1:
            bad = bytearray(f)
            bad[-3] ^= 0x5A  # payload (or v1 last payload) byte: CRC fails
            parts.append(bytes(bad))
            n_bad += 1
        elif r == 2:
            parts.append(bytes([0xFD, 0xC8, 0, 0, 0, 1, 1, 0x34, 0x12, 0x7F]))  # unknown id 0x7F1234
            n_unknown += 1
        parts.append(f)
    stream = b"".join(parts)
    for chunk in (1, 50, 100000):
        got, sp = _split(stream, chunk)
        assert [g.raw for g in got] == frames  # nothing lost, nothing invented
        assert sp.stats.bad_crc >= n_bad and sp.stats.unknown_id >= n_unknown
        assert sp.stats.garbage_bytes > 0


def test_truncated_frame_does_not_hold_back_the_next_one():
    """A frame cut short, whose claimed length reaches past the data, must not swallow or delay the next.

    (pymavlink's parser waits for the claimed 267 bytes here: on a lockstep link, a deadlock.)
    """
    link = new_link(1, 1)
    cut = mavlink2.MAVLink_encapsulated_data_message(1, [0x22] * 253).pack(link)[:40]
    answer = mavlink2.MAVLink_hil_actuator_controls_message(8000, [0.5] * 16, 129, 1).pack(link)
    sp = FrameSplitter()
    sp.feed(cut + answer)
    f = sp.next_frame()
    assert f is not None and f.msgid == 93 and f.raw == answer
    assert sp.stats.truncated == 1 and sp.stats.garbage_bytes == 40
    assert sp.next_frame() is None


def test_incomplete_frame_waits_for_its_rest():
    link = new_link(1, 1)
    answer = mavlink2.MAVLink_hil_actuator_controls_message(8000, [0.5] * 16, 129, 1).pack(link)
    sp = FrameSplitter()
    sp.feed(answer[:50])
    assert sp.next_frame() is None and sp.pending() == 50
    sp.feed(answer[50:])
    assert sp.next_frame().raw == answer and sp.stats.truncated == 0


def test_signed_frames_are_framed():
    link = new_link(1, 1)
    link.signing.secret_key = bytes(range(32))
    link.signing.sign_outgoing = True
    link.signing.link_id = 0
    link.signing.timestamp = 1
    raw = mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(link)
    assert raw[2] & 1 and len(raw) == 12 + 9 + 13
    sp = FrameSplitter()
    sp.feed(b"\x00" + raw)
    f = sp.next_frame()
    assert f is not None and f.raw == raw and f.msgid == 0


def test_fast_actuator_decoder_matches_pymavlink():
    rng = random.Random(3)
    link = new_link(1, 1)
    parser = new_link(255, 0)
    for i in range(200):
        controls = [rng.uniform(-1, 1) for _ in range(16)] if i % 4 else [0.0] * 16
        mode = rng.choice((0, 1, 129))
        raw = mavlink2.MAVLink_hil_actuator_controls_message(rng.randrange(1 << 40), controls, mode, 1).pack(
            link
        )
        sp = FrameSplitter()
        sp.feed(raw)
        f = sp.next_frame()
        ref = actuator_controls_from_mavlink(parser.parse_buffer(raw)[0])
        assert actuator_controls_from_payload(f.payload) == ref
