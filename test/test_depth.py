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

"""The depth segmenter (crop:=depth) on hand-built planes and blobs, and the depth message decoder."""

from types import SimpleNamespace

import numpy as np
import pytest

from ros2_circlat.depth import (
    DepthError,
    depth_metres,
    fit_plane,
    height_above_plane,
    mask_from_depth,
    object_position,
    segment_depth,
)


def tilted_table(h=120, w=160, z0=0.6, a=4e-4, b=-9e-4):
    """Depth (metres) of a plane whose inverse depth is 1/z0 + a u + b v: a table seen by a tilted camera."""
    vv, uu = np.mgrid[0:h, 0:w]
    return (1.0 / (1.0 / z0 + a * uu + b * vv)).astype(np.float32)


def box(depth, x0, y0, bw, bh, height):
    """A block standing ``height`` metres out of the plane (closer to the camera) over the given pixels."""
    d = depth.copy()
    d[y0 : y0 + bh, x0 : x0 + bw] -= height
    return d


def depth_message(depth_m, encoding="32FC1", bigendian=False):
    if encoding == "32FC1":
        arr = depth_m.astype(">f4" if bigendian else "<f4")
    else:
        arr = np.nan_to_num(np.round(depth_m * 1000), nan=0).astype(">u2" if bigendian else "<u2")
    h, w = depth_m.shape
    return SimpleNamespace(
        height=h, width=w, encoding=encoding, is_bigendian=int(bigendian), step=w * arr.itemsize, data=arr.tobytes()
    )


def test_plane_fit_recovers_the_inverse_depth_plane():
    d = box(tilted_table(), 60, 40, 30, 20, 0.05)  # a block on it is an outlier
    plane, share = fit_plane(d)
    assert np.allclose(plane, [4e-4, -9e-4, 1 / 0.6], atol=1e-6)
    assert 0.9 < share < 0.99  # the block's 600 of 19200 pixels are not on the plane


def test_the_blob_nearest_the_centre_is_the_object_and_others_are_not():
    d = box(
        box(tilted_table(), 70, 50, 24, 18, 0.04), 5, 5, 20, 20, 0.08
    )  # the object near the centre, a taller one at a corner
    seg = segment_depth(d)
    want = np.zeros(d.shape, bool)
    want[50:68, 70:94] = True
    assert np.array_equal(seg.mask > 0, want)
    assert seg.blobs == 2 and seg.valid_share == 1.0
    # a region of interest picks the other blob
    corner = segment_depth(d, roi=(0, 0, 30, 30)).mask > 0
    assert corner[5:25, 5:25].all() and corner.sum() == 400
    # the height map: the block's height, the table at 0
    ht = height_above_plane(d, seg.plane)
    assert np.allclose(ht[55, 80], 0.04, atol=1e-4) and abs(ht[100, 150]) < 1e-4


def test_holes_of_no_return_and_zeros_are_neither_object_nor_plane():
    d = box(tilted_table(), 70, 50, 24, 18, 0.04)
    d[::5, ::3] = np.nan  # a speckle of no return everywhere
    d[58, 80] = 0.0  # a zero in the object
    d[0:10, :] = np.inf
    seg = segment_depth(d)
    on = seg.mask > 0
    # the holes inside the object are closed (a hole on its very corner stays unknown), nothing outside it
    assert on[50:68, 70:94].sum() >= 24 * 18 - 2
    assert on.sum() == on[50:68, 70:94].sum()


@pytest.mark.parametrize(
    "make, says",
    [
        (lambda: np.full((60, 80), np.nan, np.float32), "have a depth"),
        (lambda: np.zeros((60, 80), np.float32), "have a depth"),
        (lambda: tilted_table(60, 80), "nothing stands"),
        (lambda: box(tilted_table(60, 80), 30, 20, 10, 10, 0.004), "nothing stands"),  # 4 mm: under min_height
    ],
)
def test_no_object_is_a_clear_error(make, says):
    with pytest.raises(DepthError, match=says):
        segment_depth(make())


def test_decimated_segmentation_of_a_vga_frame_matches_full_resolution():
    d = box(tilted_table(480, 640, a=1e-4, b=-2e-4), 280, 200, 90, 70, 0.05)
    full = segment_depth(d).mask > 0
    fast = mask_from_depth(d, max_side=320) > 0
    assert fast.shape == full.shape
    assert (fast != full).sum() <= 2 * (90 + 70) * 2  # at most the border's pixels, two deep


@pytest.mark.parametrize("encoding", ["32FC1", "16UC1"])
@pytest.mark.parametrize("bigendian", [False, True])
def test_depth_messages_decode_to_metres_with_nan_for_no_return(encoding, bigendian):
    d = tilted_table(12, 16)
    d[3, 4] = np.nan
    got = depth_metres(depth_message(d, encoding, bigendian))
    assert np.isnan(got[3, 4]) and np.isfinite(got).sum() == 12 * 16 - 1
    tol = 1e-6 if encoding == "32FC1" else 5e-4  # millimetres
    assert np.allclose(got[np.isfinite(got)], d[np.isfinite(d)], atol=tol)


def test_bad_depth_messages_are_refused_with_the_reason():
    m = depth_message(tilted_table(12, 16))
    m.encoding = "rgb8"
    with pytest.raises(DepthError, match="16UC1"):
        depth_metres(m)
    m = depth_message(tilted_table(12, 16))
    m.data = m.data[:100]
    with pytest.raises(DepthError, match="needs more"):
        depth_metres(m)


def test_object_position_is_the_back_projected_centre_of_the_visible_surface():
    """A table 0.8 m away, a block whose top is 0.75 m away on pixels x 20..43, y 30..45, intrinsics fx
    200, fy 220, cx 63.5, cy 47.5: the top's centre (31.5, 37.5) px back-projects to ((31.5 - 63.5) 0.75
    / 200, (37.5 - 47.5) 0.75 / 220, 0.75) m; a masked pixel without depth is left out; no depth or
    unusable intrinsics give None."""
    depth = np.full((96, 128), 0.8, np.float32)
    depth[30:46, 20:44] = 0.75
    mask = segment_depth(depth).mask
    assert (mask > 0).sum() == 16 * 24
    k = (200.0, 220.0, 63.5, 47.5)
    x, y, z = object_position(depth, mask, k)
    assert (x, y, z) == pytest.approx((-0.12, -10 * 0.75 / 220, 0.75), abs=1e-6)
    depth[30, 20] = np.nan  # a hole of no return in the object
    assert object_position(depth, mask, k) == pytest.approx((x, y, z), abs=2e-4)
    assert object_position(np.full_like(depth, np.nan), mask, k) is None
    assert object_position(depth, mask, (0.0, 220.0, 63.5, 47.5)) is None
    assert object_position(depth, mask, (float("nan"), 220.0, 63.5, 47.5)) is None
