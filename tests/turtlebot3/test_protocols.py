"""The device protocols: the WindSonic manual's frames, the MQ-3 line protocol, drops by
reason, sequence gaps, and fuzzing (arbitrary bytes, arbitrary chunk boundaries)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from oslkit_plugins.turtlebot3.protocols import (MQ3Frame, MQ3Parser, WindSonicFrame,
                                                 WindSonicParser, encode_mq3, encode_windsonic,
                                                 xor_checksum)
from oslkit_plugins.turtlebot3.protocols.windsonic import UNITS_TO_MPS

#: Gill WindSonic manual 1405-PS-0019, §9.1: the polar continuous example, byte for byte
MANUAL_POLAR = b"\x02Q,229,002.74,M,00,\x0316\r\n"
#: a capture from a real unit (knots), as quoted in public code
CAPTURE_KNOTS = b"\x02Q,194,000.04,N,00,\x0315\r\n"
#: the manual's calm example (no direction below 0.05 m/s), with its checksum recomputed
MANUAL_CALM = b"\x02Q,,000.03,M,00,\x032D\r\n"


def _feed_all(parser, data: bytes, cuts: list[int] = ()):
    frames, last = [], 0
    for cut in sorted(set(c for c in cuts if 0 < c < len(data))) + [len(data)]:
        frames += parser.feed(data[last:cut])
        last = cut
    return frames


# ------------------------------------------------------------------------------ WindSonic
def test_windsonic_manual_example_parses():
    p = WindSonicParser()
    (frame,) = p.feed(MANUAL_POLAR)
    assert frame == WindSonicFrame("Q", 229, 2.74, "M", 2.74, "00")
    assert xor_checksum(b"Q,229,002.74,M,00,") == 0x16  # the manual's printed checksum
    assert p.stats.frames == 1 and p.stats.total_dropped == 0


def test_windsonic_calm_frame_has_no_direction_and_knots_convert():
    p = WindSonicParser()
    calm, knots = p.feed(MANUAL_CALM + CAPTURE_KNOTS)
    assert calm.direction_deg is None and calm.speed_mps == pytest.approx(0.03)
    assert knots.direction_deg == 194 and knots.units == "N"
    assert knots.speed_mps == pytest.approx(0.04 * 0.514444, rel=1e-5)


@pytest.mark.parametrize("units", sorted(UNITS_TO_MPS))
def test_windsonic_every_units_letter(units):
    (frame,) = WindSonicParser().feed(encode_windsonic(10, 1.0, units=units))
    assert frame.speed_mps == pytest.approx(UNITS_TO_MPS[units])


def test_windsonic_wraparound_direction_is_reduced():
    (frame,) = WindSonicParser().feed(encode_windsonic(450, 1.0))
    assert frame.direction_deg == 90


@pytest.mark.parametrize("data,reason", [
    (MANUAL_POLAR.replace(b"\x0316", b"\x0317") + MANUAL_POLAR, "checksum"),
    (b"\x02Q,229,00" + MANUAL_POLAR, "truncated"),          # cut short by the next frame
    (b"\x02Q,229,002.74,M,00,\r\n" + MANUAL_POLAR, "truncated"),  # line ended before ETX
    (b"\x02Q,229,002.74,M,00,\x03\x02Q,229,002.74,M,00,\x0316", "truncated"),  # no checksum
    (b"\xff\x00noise\r\n" + MANUAL_POLAR, "garbage"),
    (encode_windsonic(229, 2.74, units="X") + MANUAL_POLAR, "malformed"),
    (encode_windsonic(229, 2.74, status="01") + MANUAL_POLAR, "status"),
    (encode_windsonic(229, 2.74, status="04") + MANUAL_POLAR, "status"),
    (encode_windsonic(229, 2.74, status="08") + MANUAL_POLAR, "device_error"),
    (encode_windsonic(229, 2.74, status="09") + MANUAL_POLAR, "device_error"),
])
def test_windsonic_bad_frames_are_counted_and_dropped(data, reason):
    p = WindSonicParser()
    frames = p.feed(data)
    assert frames == [WindSonicFrame("Q", 229, 2.74, "M", 2.74, "00")]  # only the good one
    assert p.stats.dropped[reason] == 1 and p.stats.total_dropped == 1


def test_windsonic_flush_counts_an_unfinished_frame():
    p = WindSonicParser()
    assert p.feed(MANUAL_POLAR[:9]) == []
    p.flush()
    assert p.stats.dropped["truncated"] == 1


# ------------------------------------------------------------------------------ MQ-3
def test_mq3_frame_format_and_banner():
    assert encode_mq3(417, 123) == b"$MQ3,417,123,0*31\r\n"
    p = MQ3Parser()
    frames = p.feed(b"# oslkit mq3_reader v1 pin=A0\r\n" + encode_mq3(417, 123))
    assert frames == [MQ3Frame(417, 123, 0)]
    assert p.banner == "oslkit mq3_reader v1 pin=A0" and p.stats.total_dropped == 0


@pytest.mark.parametrize("data,reason", [
    (b"$MQ3,1,100,0*%02X\r\n" % (xor_checksum(b"MQ3,1,100,0") ^ 1) + encode_mq3(2, 100),
     "checksum"),
    (b"$MQ3,1,10" + encode_mq3(2, 100), "truncated"),
    (b"$MQ3,1,100,0\r\n" + encode_mq3(2, 100), "truncated"),
    (b"\x00\xffline noise\r\n" + encode_mq3(2, 100), "garbage"),
    (b"$" + b"9" * 60 + b"\r\n" + encode_mq3(2, 100), "garbage"),
    (b"$XX3,1,100,0*%02X\r\n" % xor_checksum(b"XX3,1,100,0") + encode_mq3(2, 100),
     "malformed"),
    (encode_mq3(1, 100, status=1) + encode_mq3(2, 100), "status"),
    (encode_mq3(1, 0, status=2) + encode_mq3(2, 100), "device_error"),
])
def test_mq3_bad_frames_are_counted_and_dropped(data, reason):
    p = MQ3Parser()
    assert p.feed(data) == [MQ3Frame(2, 100, 0)]
    assert p.stats.dropped[reason] == 1 and p.stats.total_dropped == 1


def test_mq3_sequence_gaps_wraps_and_restarts():
    p = MQ3Parser()
    seqs = [65534, 65535, 0, 3, 4, 0, 1]  # a wrap, a gap of 2, a board reset
    frames = p.feed(b"".join(encode_mq3(s, 100) for s in seqs))
    assert [f.seq for f in frames] == seqs
    assert (p.stats.gaps, p.stats.gap_frames, p.stats.restarts) == (1, 2, 1)


def test_mq3_frames_dropped_for_status_keep_the_sequence():
    p = MQ3Parser()
    p.feed(encode_mq3(0, 100) + encode_mq3(1, 100, status=1) + encode_mq3(2, 100))
    assert p.stats.gap_frames == 0 and p.stats.dropped["status"] == 1


# ------------------------------------------------------------------------------ fuzzing
def _valid_windsonic(frame: WindSonicFrame) -> bool:
    return (frame.status == "00" and frame.units in UNITS_TO_MPS and frame.speed >= 0
            and (frame.direction_deg is None or 0 <= frame.direction_deg < 360)
            and len(frame.unit_id) == 1 and frame.unit_id.isupper())


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400), st.lists(st.integers(0, 400), max_size=20))
def test_arbitrary_bytes_never_crash_or_yield_invalid_frames(data, cuts):
    for frame in _feed_all(WindSonicParser(), data, cuts):
        assert _valid_windsonic(frame)
    for frame in _feed_all(MQ3Parser(), data, cuts):
        assert frame.status == 0 and 0 <= frame.seq < 65536 and 0 <= frame.adc_counts < 65536


_ws_frames = st.builds(
    encode_windsonic, st.one_of(st.none(), st.integers(0, 359)),
    st.floats(0, 60, allow_nan=False).map(lambda x: round(x, 2)),
    st.sampled_from(sorted(UNITS_TO_MPS)), st.sampled_from(["00", "00", "01", "08"]))
_noise = st.sampled_from([b"", b"\r\n", b"junk", b"\x02Q,1", b"\xff", b"$MQ3,1"])
_mq3_frames = st.builds(encode_mq3, st.integers(0, 65535), st.integers(0, 1023),
                        st.sampled_from([0, 0, 0, 1, 2]))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(_ws_frames, _mq3_frames, _noise), min_size=1, max_size=15),
       st.lists(st.integers(0, 2000), max_size=30))
def test_frames_split_anywhere_parse_identically(items, cuts):
    """Both parsers give the same frames and the same counters whatever the chunking."""
    ws = b"".join(w + n for w, _, n in items)
    mq = b"".join(m + n for _, m, n in items)
    for parser_cls, data in ((WindSonicParser, ws), (MQ3Parser, mq)):
        whole, split = parser_cls(), parser_cls()
        assert _feed_all(split, data, cuts) == whole.feed(data)
        assert split.stats.as_dict() == whole.stats.as_dict()


@settings(max_examples=100, deadline=None)
@given(st.lists(_ws_frames, min_size=1, max_size=10), st.lists(st.integers(0, 500), max_size=10))
def test_every_valid_windsonic_frame_is_returned(frames, cuts):
    data = b"".join(frames)
    got = _feed_all(WindSonicParser(), data, cuts)
    assert len(got) == sum(1 for f in frames if b",00,\x03" in f)
