"""sensor_msgs/Image and CompressedImage <-> numpy, without cv_bridge or rclpy.

Works on any object with the Image fields (rclpy messages, rosbags messages): ``height``,
``width``, ``encoding``, ``is_bigendian``, ``step``, ``data``. Decoding honours ``step`` row
padding and ``is_bigendian`` and returns RGB (h, w, 3) or grey (h, w, 1) uint8.
"""
from __future__ import annotations

import numpy as np

from .errors import CirclatError

# encoding -> (channels, bytes per channel, channel order)
ENCODINGS = {
    "rgb8": (3, 1, "rgb"), "bgr8": (3, 1, "bgr"), "rgba8": (4, 1, "rgba"), "bgra8": (4, 1, "bgra"),
    "mono8": (1, 1, "mono"), "mono16": (1, 2, "mono"),
    "8UC1": (1, 1, "mono"), "8UC3": (3, 1, "bgr"), "8UC4": (4, 1, "bgra"), "16UC1": (1, 2, "mono"),
}
MAX_SIDE = 16384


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


def decode_image(msg) -> np.ndarray:
    enc = str(msg.encoding)
    if enc not in ENCODINGS:
        raise ImageDecodeError("encoding", f"unsupported encoding {enc!r}; supported: {', '.join(ENCODINGS)}.")
    ch, bpc, order = ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if not (0 < h <= MAX_SIDE and 0 < w <= MAX_SIDE):
        raise ImageDecodeError("size", f"image size {w}x{h} is empty or too large.")
    row = w * ch * bpc
    if step < row:
        raise ImageDecodeError("size", f"step {step} is smaller than width*channels*bytes = {row} ({enc}, width {w}).")
    buf = as_bytes(msg.data)
    need = step * (h - 1) + row
    if buf.size < need:
        raise ImageDecodeError("truncated", f"data has {buf.size} bytes, a {w}x{h} {enc} image with step {step} needs {need}.")
    rows = np.lib.stride_tricks.as_strided(buf, shape=(h, row), strides=(step, 1))
    if bpc == 2:
        dt = np.dtype(">u2" if msg.is_bigendian else "<u2")
        img16 = np.ascontiguousarray(rows).view(dt).reshape(h, w, ch)
        img = (img16 >> 8).astype(np.uint8)
    else:
        img = rows.reshape(h, w, ch)
    if order == "bgr":
        img = img[:, :, ::-1]
    elif order == "rgba":
        img = img[:, :, :3]
    elif order == "bgra":
        img = img[:, :, 2::-1]
    return np.ascontiguousarray(img)


def decode_compressed(msg) -> np.ndarray:
    import cv2

    buf = as_bytes(msg.data)
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if buf.size else None
    if img is None:
        raise ImageDecodeError("truncated", f"compressed image ({msg.format!r}, {buf.size} bytes) cannot be decoded.")
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    if img.ndim == 2:
        return img[:, :, None]
    return np.ascontiguousarray(cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2RGB))


def image_fields(img: np.ndarray, encoding: str = "rgb8") -> dict:
    """uint8 RGB (h, w, 3) or grey (h, w[, 1]) -> Image fields in ``encoding`` (rgb8, bgr8, mono8...)."""
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    ch, bpc, order = ENCODINGS[encoding]
    if ch == 1:
        if img.ndim == 3:
            img = (img[:, :, :3].astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)).astype(np.uint8)
        arr = img.astype(np.uint16) * 257 if bpc == 2 else img
        arr = arr[:, :, None]
    else:
        if img.ndim == 2:
            img = np.repeat(img[:, :, None], 3, axis=2)
        arr = {"rgb": img, "bgr": img[:, :, ::-1], "rgba": np.dstack([img, np.full(img.shape[:2], 255, np.uint8)]),
               "bgra": np.dstack([img[:, :, ::-1], np.full(img.shape[:2], 255, np.uint8)])}[order]
    arr = np.ascontiguousarray(arr)
    h, w = arr.shape[:2]
    return {"height": h, "width": w, "encoding": encoding, "is_bigendian": 0, "step": w * ch * bpc,
            "data": arr.astype("<u2").tobytes() if bpc == 2 else arr.tobytes()}
