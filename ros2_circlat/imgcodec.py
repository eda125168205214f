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

"""sensor_msgs/Image and CompressedImage <-> numpy, without cv_bridge or rclpy.

Works on any object with the Image fields (rclpy messages, rosbags messages): ``height``,
``width``, ``encoding``, ``is_bigendian``, ``step``, ``data``. Decoding honours ``step`` row
padding and ``is_bigendian`` and returns RGB (h, w, 3) or grey (h, w, 1) uint8.

16-bit intensity (``mono16``, ``rgb16``..., 16-bit PNG/TIFF) keeps its high byte. ``8UC3``/``8UC4``
are read as OpenCV's BGR/BGRA (cv_bridge's reading). Packed 4:2:2 (``uyvy``/``yuv422``,
``yuyv``/``yuv422_yuy2``) and Bayer mosaics (``bayer_rggb8``...) are converted with OpenCV's BT.601
and bilinear demosaicing, as cv_bridge does. Depth images (``16UC1``,
``32FC1``: millimetres or metres, not brightness) and any other pixel type are refused with the
reason, never squeezed into brightness. The declared size is checked against ``max_pixels``
before a compressed image is decoded (a small PNG can declare 20000 x 20000 pixels).
"""

from __future__ import annotations

import numpy as np

from .errors import CirclatError

# encoding -> (channels, bytes per channel, channel order)
ENCODINGS = {
    "rgb8": (3, 1, "rgb"),
    "bgr8": (3, 1, "bgr"),
    "rgba8": (4, 1, "rgba"),
    "bgra8": (4, 1, "bgra"),
    "mono8": (1, 1, "mono"),
    "mono16": (1, 2, "mono"),
    "8UC1": (1, 1, "mono"),
    "8UC3": (3, 1, "bgr"),
    "8UC4": (4, 1, "bgra"),
    "rgb16": (3, 2, "rgb"),
    "bgr16": (3, 2, "bgr"),
    "rgba16": (4, 2, "rgba"),
    "bgra16": (4, 2, "bgra"),
    # packed 4:2:2 (two pixels in four bytes) and raw Bayer mosaics, as cv_bridge reads them
    "uyvy": (2, 1, "uyvy"),
    "yuv422": (2, 1, "uyvy"),
    "yuyv": (2, 1, "yuyv"),
    "yuv422_yuy2": (2, 1, "yuyv"),
    "bayer_rggb8": (1, 1, "bayer_rggb"),
    "bayer_bggr8": (1, 1, "bayer_bggr"),
    "bayer_gbrg8": (1, 1, "bayer_gbrg"),
    "bayer_grbg8": (1, 1, "bayer_grbg"),
}
# OpenCV names a Bayer pattern by its second row's second and third pixels (cv_bridge's mapping)
_CV_CODES = {
    "uyvy": "COLOR_YUV2RGB_UYVY",
    "yuyv": "COLOR_YUV2RGB_YUY2",
    "bayer_rggb": "COLOR_BayerBG2RGB",
    "bayer_bggr": "COLOR_BayerRG2RGB",
    "bayer_gbrg": "COLOR_BayerGR2RGB",
    "bayer_grbg": "COLOR_BayerGB2RGB",
}
DEPTH_ENCODINGS = ("16UC1", "32FC1", "16SC1", "32SC1", "64FC1")
MAX_SIDE = 16384
MAX_PIXELS = 4096 * 4096  # the node's default max_pixels


class ImageDecodeError(CirclatError):
    """A malformed image message; ``kind`` is the diagnostics counter it belongs to."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def as_bytes(data) -> np.ndarray:
    """A flat uint8 view of message data: bytes, array.array (rclpy), numpy (rosbags) or a list."""
    if isinstance(data, np.ndarray):
        return data.reshape(-1).view(np.uint8)
    try:
        return np.frombuffer(data, np.uint8)
    except TypeError:
        return np.asarray(data, np.uint8).reshape(-1)


def _check_size(w: int, h: int, max_pixels: int | None) -> None:
    if not (0 < h <= MAX_SIDE and 0 < w <= MAX_SIDE):
        raise ImageDecodeError("size", f"image size {w}x{h} is empty or too large (side limit {MAX_SIDE}).")
    if max_pixels is not None and w * h > max_pixels:
        raise ImageDecodeError("size", f"image size {w}x{h} = {w * h} pixels exceeds max_pixels {max_pixels}.")


def decode_image(msg, max_pixels: int | None = None) -> np.ndarray:
    enc = str(msg.encoding)
    if enc in DEPTH_ENCODINGS:
        raise ImageDecodeError(
            "depth",
            f"encoding {enc!r} is a depth image, not brightness; publish the camera's colour or mono image "
            f"here (supported: {', '.join(ENCODINGS)}) and the aligned depth on <image topic>/depth with crop:=depth.",
        )
    if enc not in ENCODINGS:
        raise ImageDecodeError("encoding", f"unsupported encoding {enc!r}; supported: {', '.join(ENCODINGS)}.")
    ch, bpc, order = ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    _check_size(w, h, max_pixels)
    if order in ("uyvy", "yuyv") and w % 2:
        raise ImageDecodeError("size", f"a {enc} image needs an even width (two pixels share U and V); got {w}.")
    row = w * ch * bpc
    if step < row:
        raise ImageDecodeError("size", f"step {step} is smaller than width*channels*bytes = {row} ({enc}, width {w}).")
    buf = as_bytes(msg.data)
    need = step * (h - 1) + row
    if buf.size < need:
        raise ImageDecodeError(
            "truncated", f"data has {buf.size} bytes, a {w}x{h} {enc} image with step {step} needs {need}."
        )
    rows = np.lib.stride_tricks.as_strided(buf, shape=(h, row), strides=(step, 1))
    if bpc == 2:
        dt = np.dtype(">u2" if msg.is_bigendian else "<u2")
        img16 = np.ascontiguousarray(rows).view(dt).reshape(h, w, ch)
        img = (img16 >> 8).astype(np.uint8)
    else:
        img = rows.reshape(h, w, ch)
    if order in _CV_CODES:
        import cv2

        src = np.ascontiguousarray(img if ch == 2 else img[:, :, 0])
        img = np.asarray(cv2.cvtColor(src, getattr(cv2, _CV_CODES[order])), np.uint8)
    elif order == "bgr":
        img = img[:, :, ::-1]
    elif order == "rgba":
        img = img[:, :, :3]
    elif order == "bgra":
        img = img[:, :, 2::-1]
    return np.ascontiguousarray(img)


def _jpeg_size(b: bytes) -> tuple[int, int]:
    i = 2
    while i + 9 < len(b):
        if b[i] != 0xFF:
            raise ValueError("bad JPEG marker")
        marker = b[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:  # no length field
            i += 2
            continue
        length = int.from_bytes(b[i + 2 : i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # start of frame
            return int.from_bytes(b[i + 7 : i + 9], "big"), int.from_bytes(b[i + 5 : i + 7], "big")
        i += 2 + length
    raise ValueError("no JPEG frame header")


def _tiff_size(b: bytes) -> tuple[int, int]:
    little = b[:2] == b"II"
    u = lambda off, n: int.from_bytes(b[off : off + n], "little" if little else "big")  # noqa: E731
    ifd = u(4, 4)
    size = {}
    for k in range(u(ifd, 2)):
        e = ifd + 2 + 12 * k
        tag, typ = u(e, 2), u(e + 2, 2)
        if tag in (256, 257):
            size[tag] = u(e + 8, 2) if typ == 3 else u(e + 8, 4)
    return size[256], size[257]


def compressed_size(buf: np.ndarray) -> tuple[int, int]:
    """(width, height) that a PNG, JPEG, TIFF or BMP stream declares, read from its header alone."""
    b = buf[:65536].tobytes()
    try:
        if b[:8] == b"\x89PNG\r\n\x1a\n" and b[12:16] == b"IHDR":
            return int.from_bytes(b[16:20], "big"), int.from_bytes(b[20:24], "big")
        if b[:2] == b"\xff\xd8":
            return _jpeg_size(b)
        if b[:4] in (b"II*\x00", b"MM\x00*"):
            return _tiff_size(buf.tobytes() if len(b) == 65536 else b)
        if b[:2] == b"BM":
            return int.from_bytes(b[18:22], "little", signed=True), abs(int.from_bytes(b[22:26], "little", signed=True))
    except (ValueError, KeyError, IndexError):
        raise ImageDecodeError("truncated", "compressed image header is malformed.") from None
    raise ImageDecodeError("truncated", "compressed image cannot be decoded: not a PNG, JPEG, TIFF or BMP stream.")


def decode_compressed(msg, max_pixels: int | None = MAX_PIXELS) -> np.ndarray:
    import cv2

    buf = as_bytes(msg.data)
    if not buf.size:
        raise ImageDecodeError("truncated", f"compressed image ({msg.format!r}) has no data.")
    w, h = compressed_size(buf)
    _check_size(w, h, max_pixels)
    try:
        img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error as e:
        raise ImageDecodeError(
            "truncated", f"compressed image ({msg.format!r}) cannot be decoded: {str(e)[:120]}"
        ) from None
    if img is None:
        raise ImageDecodeError("truncated", f"compressed image ({msg.format!r}, {buf.size} bytes) cannot be decoded.")
    if img.dtype == np.uint16:
        img = (np.asarray(img, np.uint16) >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise ImageDecodeError(
            "depth",
            f"compressed image ({msg.format!r}) holds {img.dtype} pixels; "
            "only 8- or 16-bit unsigned images are brightness.",
        )
    if img.ndim == 2:
        return img[:, :, None]
    if img.shape[2] == 1:
        return np.ascontiguousarray(img)
    if img.shape[2] not in (3, 4):
        raise ImageDecodeError(
            "depth", f"compressed image ({msg.format!r}) has {img.shape[2]} channels; use 1, 3 or 4."
        )
    return np.ascontiguousarray(img[:, :, 2::-1])  # BGR(A) -> RGB


def image_fields(img: np.ndarray, encoding: str = "rgb8") -> dict:
    """uint8 RGB (h, w, 3) or grey (h, w[, 1]) -> Image fields in ``encoding`` (rgb8, bgr8, mono8...)."""
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    ch, bpc, order = ENCODINGS[encoding]
    if order in _CV_CODES:
        raise CirclatError(f"writing {encoding} images is not supported; use rgb8, bgr8, mono8 or their 16-bit forms.")
    if ch == 1:
        if img.ndim == 3:
            img = (img[:, :, :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)).astype(np.uint8)
        arr = img.astype(np.uint16) * 257 if bpc == 2 else img
        arr = arr[:, :, None]
    else:
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        arr = {
            "rgb": img,
            "bgr": img[:, :, ::-1],
            "rgba": np.dstack([img, np.full(img.shape[:2], 255, np.uint8)]),
            "bgra": np.dstack([img[:, :, ::-1], np.full(img.shape[:2], 255, np.uint8)]),
        }[order]
        if bpc == 2:
            arr = arr.astype(np.uint16) * 257
    arr = np.ascontiguousarray(arr)
    h, w = arr.shape[:2]
    return {
        "height": h,
        "width": w,
        "encoding": encoding,
        "is_bigendian": 0,
        "step": w * ch * bpc,
        "data": arr.astype("<u2").tobytes() if bpc == 2 else arr.tobytes(),
    }
