# Copyright 2026 ros2_circlat maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from ros2_circlat.imgcodec import ENCODINGS, ImageDecodeError, decode_compressed, decode_image, image_fields


@pytest.fixture
def rgb():
    return np.random.default_rng(0).integers(0, 255, (7, 5, 3), dtype=np.uint8)


def msg(**f):
    return SimpleNamespace(**f)


@pytest.mark.parametrize("enc", ["rgb8", "bgr8", "rgba8", "bgra8", "8UC3"])
def test_colour_encodings_round_trip(rgb, enc):
    assert np.array_equal(decode_image(msg(**image_fields(rgb, enc))), rgb)


@pytest.mark.parametrize("enc", ["mono8", "8UC1", "mono16"])
def test_grey_encodings(enc):
    g = np.arange(35, dtype=np.uint8).reshape(7, 5) * 7
    out = decode_image(msg(**image_fields(g, enc)))
    assert out.shape == (7, 5, 1) and np.array_equal(out[:, :, 0], g)


def test_step_padding_and_big_endian():
    g16 = np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000
    rows = g16.astype(">u2").tobytes()
    padded = b"".join(rows[i * 8 : (i + 1) * 8] + b"\xff" * 6 for i in range(3))
    out = decode_image(msg(height=3, width=4, encoding="mono16", is_bigendian=1, step=14, data=padded))
    assert np.array_equal(out[:, :, 0], (g16 >> 8).astype(np.uint8))
    rgb = np.random.default_rng(1).integers(0, 255, (4, 3, 3), dtype=np.uint8)
    data = b"".join(rgb[i].tobytes() + b"\x00" * 3 for i in range(4))
    assert np.array_equal(
        decode_image(msg(height=4, width=3, encoding="rgb8", is_bigendian=0, step=12, data=data)), rgb
    )
    assert np.array_equal(
        decode_image(
            msg(height=4, width=3, encoding="rgb8", is_bigendian=0, step=12, data=np.frombuffer(data, np.uint8))
        ),
        rgb,
    )  # rosbags gives numpy


@pytest.mark.parametrize(
    "bad,kind",
    [
        (dict(encoding="nv12_weird"), "encoding"),
        (dict(step=2), "size"),
        (dict(width=0), "size"),
        (dict(data=b"\x00" * 10), "truncated"),
        (dict(height=100000), "size"),
    ],
)
def test_malformed_messages_raise_with_a_kind(rgb, bad, kind):
    f = {**image_fields(rgb, "rgb8"), **bad}
    with pytest.raises(ImageDecodeError) as e:
        decode_image(msg(**f))
    assert e.value.kind == kind and str(e.value)


# hand-built bytes, one 2x1 image per encoding: pixel (10, 20, 30) then (40, 50, 60); grey 0x12, 0xab
HAND_BUILT = {
    "rgb8": (bytes([10, 20, 30, 40, 50, 60]), [[10, 20, 30], [40, 50, 60]]),
    "bgr8": (bytes([30, 20, 10, 60, 50, 40]), [[10, 20, 30], [40, 50, 60]]),
    "8UC3": (bytes([30, 20, 10, 60, 50, 40]), [[10, 20, 30], [40, 50, 60]]),
    "rgba8": (bytes([10, 20, 30, 255, 40, 50, 60, 0]), [[10, 20, 30], [40, 50, 60]]),
    "bgra8": (bytes([30, 20, 10, 255, 60, 50, 40, 0]), [[10, 20, 30], [40, 50, 60]]),
    "8UC4": (bytes([30, 20, 10, 255, 60, 50, 40, 0]), [[10, 20, 30], [40, 50, 60]]),
    "mono8": (bytes([0x12, 0xAB]), [[0x12], [0xAB]]),
    "8UC1": (bytes([0x12, 0xAB]), [[0x12], [0xAB]]),
    "mono16": (bytes([0x99, 0x12, 0x01, 0xAB]), [[0x12], [0xAB]]),  # little-endian: the high byte is kept
    "rgb16": (bytes([0, 10, 0, 20, 0, 30, 0, 40, 0, 50, 0, 60]), [[10, 20, 30], [40, 50, 60]]),
    "bgr16": (bytes([0, 30, 0, 20, 0, 10, 0, 60, 0, 50, 0, 40]), [[10, 20, 30], [40, 50, 60]]),
    "rgba16": (bytes([0, 10, 0, 20, 0, 30, 255, 255, 0, 40, 0, 50, 0, 60, 0, 0]), [[10, 20, 30], [40, 50, 60]]),
    "bgra16": (bytes([0, 30, 0, 20, 0, 10, 255, 255, 0, 60, 0, 50, 0, 40, 0, 0]), [[10, 20, 30], [40, 50, 60]]),
}
CONVERTED = {"uyvy", "yuv422", "yuyv", "yuv422_yuy2", "bayer_rggb8", "bayer_bggr8", "bayer_gbrg8", "bayer_grbg8"}


@pytest.mark.parametrize("enc", sorted(HAND_BUILT))
def test_hand_built_bytes_of_every_encoding(enc):
    data, want = HAND_BUILT[enc]
    out = decode_image(msg(height=1, width=2, encoding=enc, is_bigendian=0, step=len(data), data=data))
    assert out.tolist() == [want]
    assert set(HAND_BUILT) | CONVERTED == set(ENCODINGS)  # every supported encoding has its fixture


# BT.601 (limited range) values of saturated red and of mid grey, from the standard, not from OpenCV
YUV_RED, RGB_RED = (81, 90, 240), (255, 0, 0)
YUV_GREY, RGB_GREY = (126, 128, 128), (128, 128, 128)


@pytest.mark.parametrize("enc,order", [("uyvy", "UYVY"), ("yuv422", "UYVY"), ("yuyv", "YUYV"), ("yuv422_yuy2", "YUYV")])
@pytest.mark.parametrize("yuv,rgb", [(YUV_RED, RGB_RED), (YUV_GREY, RGB_GREY)])
def test_packed_422_hand_built(enc, order, yuv, rgb):
    y, u, v = yuv
    quad = bytes([u, y, v, y]) if order == "UYVY" else bytes([y, u, y, v])  # two pixels in four bytes
    data = quad * 4  # 8 x 1 pixels
    out = decode_image(msg(height=1, width=8, encoding=enc, is_bigendian=0, step=16, data=data))
    assert out.shape == (1, 8, 3) and np.abs(out.astype(int) - np.array(rgb)).max() <= 3, out[0, 0]


BAYER = {"bayer_rggb8": "RGGB", "bayer_bggr8": "BGGR", "bayer_gbrg8": "GBRG", "bayer_grbg8": "GRBG"}


@pytest.mark.parametrize("enc", sorted(BAYER))
def test_bayer_mosaic_hand_built(enc):
    """A uniform colour laid out in the encoding's 2x2 pattern: demosaicing gives that colour back."""
    colour = {"R": 200, "G": 120, "B": 40}
    pat = BAYER[enc]
    tile = [[colour[pat[0]], colour[pat[1]]], [colour[pat[2]], colour[pat[3]]]]
    mosaic = np.tile(np.array(tile, np.uint8), (4, 4))  # 8 x 8
    out = decode_image(msg(height=8, width=8, encoding=enc, is_bigendian=0, step=8, data=mosaic.tobytes()))
    assert out.shape == (8, 8, 3)
    assert np.abs(out[2:6, 2:6].astype(int) - np.array([200, 120, 40])).max() <= 2, out[3, 3]


def test_odd_width_422_is_refused():
    with pytest.raises(ImageDecodeError, match="even width"):
        decode_image(msg(height=1, width=3, encoding="uyvy", is_bigendian=0, step=8, data=bytes(8)))


@pytest.mark.parametrize("enc", ["16UC1", "32FC1"])
def test_depth_images_are_refused_with_the_reason(enc):
    with pytest.raises(ImageDecodeError, match="depth image") as e:
        decode_image(msg(height=1, width=2, encoding=enc, is_bigendian=0, step=8, data=bytes(8)))
    assert e.value.kind == "depth"  # counted as errors_depth, with the way to use it (crop:=depth)
    assert "crop:=depth" in str(e.value)


def png_bytes(width, height, raw_rows: bytes, colour_type=2, bit_depth=8) -> bytes:
    """A PNG written from the specification (signature, IHDR, IDAT, IEND with CRCs), not by OpenCV."""
    import struct
    import zlib

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, colour_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw_rows)) + chunk(b"IEND", b"")


def test_compressed_hand_built_png():
    rgb = png_bytes(2, 1, b"\x00" + bytes([10, 20, 30, 40, 50, 60]))  # filter byte 0, then the row
    assert decode_compressed(msg(format="png", data=rgb)).tolist() == [[[10, 20, 30], [40, 50, 60]]]
    g16 = png_bytes(2, 1, b"\x00" + bytes([0x12, 0x99, 0xAB, 0x01]), colour_type=0, bit_depth=16)  # big-endian
    assert decode_compressed(msg(format="png", data=g16)).tolist() == [[[0x12], [0xAB]]]


def test_compressed_size_is_checked_before_decoding():
    bomb = png_bytes(12000, 12000, b"")  # 60 bytes declaring 144 M pixels
    with pytest.raises(ImageDecodeError, match="max_pixels") as e:
        decode_compressed(msg(format="png", data=bomb), max_pixels=4096 * 4096)
    assert e.value.kind == "size"
    with pytest.raises(ImageDecodeError, match="side limit"):
        decode_compressed(msg(format="png", data=png_bytes(20000, 20000, b"")), max_pixels=None)
    with pytest.raises(ImageDecodeError, match="max_pixels"):
        decode_image(
            msg(height=100, width=100, encoding="mono8", is_bigendian=0, step=100, data=bytes(10**4)), max_pixels=9999
        )


@pytest.mark.parametrize("ext", [".jpg", ".png", ".tiff", ".bmp"])
def test_compressed_header_sizes(ext):
    from ros2_circlat.imgcodec import compressed_size

    _ok, buf = cv2.imencode(ext, np.zeros((37, 53, 3), np.uint8))
    assert compressed_size(buf.reshape(-1)) == (53, 37)


@pytest.mark.parametrize("dtype", [np.int16, np.int32, np.float32, np.float64])
def test_compressed_tiff_of_other_pixel_types_is_refused(dtype):
    ok, tif = cv2.imencode(".tiff", np.ones((4, 5, 3), dtype))
    assert ok
    with pytest.raises(ImageDecodeError, match="pixels") as e:
        decode_compressed(msg(format="tiff", data=tif.tobytes()))
    assert e.value.kind == "depth"


def test_compressed(rgb):
    _ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    assert np.array_equal(decode_compressed(msg(format="png", data=png.tobytes())), rgb)
    with pytest.raises(ImageDecodeError, match="cannot be decoded"):
        decode_compressed(msg(format="jpeg", data=b"not a jpeg"))


def test_all_documented_encodings_known():
    assert {"rgb8", "bgr8", "rgba8", "bgra8", "mono8", "mono16", "8UC1", "8UC3"} <= set(ENCODINGS)
