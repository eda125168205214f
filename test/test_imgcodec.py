from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from ros2_circlat.imgcodec import ENCODINGS, ImageDecodeError, decode_compressed, decode_image, image_fields
from ros2_circlat.pairing import StampPairer


@pytest.fixture
def rgb():
    return np.random.default_rng(0).integers(0, 255, (7, 5, 3), dtype=np.uint8)


def msg(**f):
    return SimpleNamespace(**f)


@pytest.mark.parametrize("enc", ["rgb8", "bgr8", "rgba8", "bgra8", "8UC3"])
def test_colour_encodings_round_trip(rgb, enc):
    assert np.array_equal(decode_image(msg(**image_fields(rgb, enc))), rgb)


@pytest.mark.parametrize("enc", ["mono8", "8UC1", "mono16", "16UC1"])
def test_grey_encodings(enc):
    g = np.arange(35, dtype=np.uint8).reshape(7, 5) * 7
    out = decode_image(msg(**image_fields(g, enc)))
    assert out.shape == (7, 5, 1) and np.array_equal(out[:, :, 0], g)


def test_step_padding_and_big_endian():
    g16 = (np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000)
    rows = g16.astype(">u2").tobytes()
    padded = b"".join(rows[i * 8:(i + 1) * 8] + b"\xff" * 6 for i in range(3))
    out = decode_image(msg(height=3, width=4, encoding="mono16", is_bigendian=1, step=14, data=padded))
    assert np.array_equal(out[:, :, 0], (g16 >> 8).astype(np.uint8))
    rgb = np.random.default_rng(1).integers(0, 255, (4, 3, 3), dtype=np.uint8)
    data = b"".join(rgb[i].tobytes() + b"\x00" * 3 for i in range(4))
    assert np.array_equal(decode_image(msg(height=4, width=3, encoding="rgb8", is_bigendian=0, step=12, data=data)), rgb)
    assert np.array_equal(decode_image(msg(height=4, width=3, encoding="rgb8", is_bigendian=0, step=12,
                                           data=np.frombuffer(data, np.uint8))), rgb)  # rosbags gives numpy


@pytest.mark.parametrize("bad,kind", [
    (dict(encoding="yuv422"), "encoding"), (dict(step=2), "size"), (dict(width=0), "size"),
    (dict(data=b"\x00" * 10), "truncated"), (dict(height=100000), "size")])
def test_malformed_messages_raise_with_a_kind(rgb, bad, kind):
    f = {**image_fields(rgb, "rgb8"), **bad}
    with pytest.raises(ImageDecodeError) as e:
        decode_image(msg(**f))
    assert e.value.kind == kind and str(e.value)


def test_compressed(rgb):
    ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    assert np.array_equal(decode_compressed(msg(format="png", data=png.tobytes())), rgb)
    with pytest.raises(ImageDecodeError, match="cannot be decoded"):
        decode_compressed(msg(format="jpeg", data=b"not a jpeg"))


def test_all_documented_encodings_known():
    assert {"rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "8UC1", "8UC3"} <= set(ENCODINGS)


def test_pairer_exact_approximate_late_and_bounded():
    p = StampPairer(slop_s=0.0, queue_size=3)
    assert p.add("reference", 10, "r10") is None
    assert p.add("current", 10, "c10") == (10, "r10", "c10")
    assert p.add("current", 5, "late") is None and p.late_dropped == 1
    for t in (20, 21, 22, 23):
        p.add("reference", t, t)
    assert p.unpaired_dropped == 1  # the queue holds 3
    assert p.add("current", 24, "c") is None  # exact: no match for 24
    p.set_slop(0.002)
    pair = p.add("current", 3_000_022, "c")  # 3 ms from the nearest reference: outside the 2 ms slop
    assert pair is None
    p2 = StampPairer(slop_s=0.005)
    p2.add("reference", 1_000_000_000, "r")
    assert p2.add("current", 1_004_000_000, "c") == (1_004_000_000, "r", "c")  # 4 ms apart
    p2.add("reference", 2_000_000_000, "r2")
    assert p2.add("current", 2_006_000_000, "c2") is None  # 6 ms > 5 ms slop
