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

"""The perturbation renderer (:mod:`ros2_circlat.data.perturb`): the turn and offset geometry,
photometric changes, blur, the sweep's families and scene backgrounds. References are built by hand
or by OpenCV, never by the code under test."""

import dataclasses
import math

import cv2
import numpy as np
import torch

from ros2_circlat.data.perturb import (
    Perturbation,
    gaussian_blur,
    render,
    rotation_affine,
    scene_backgrounds,
    sweep_families,
    to_uint8,
)
from ros2_circlat.data.textures import make_sources


def dot_source(x: int, y: int, size: int = 64) -> tuple[torch.Tensor, torch.Tensor]:
    img = torch.zeros(1, 3, size, size)
    img[0, :, y, x] = 1.0
    return img, (img[:, :1] > 0).float()


def peak(img: torch.Tensor) -> tuple[int, int]:
    a = img[0, 0]
    i = int(torch.argmax(a))
    return i % a.shape[1], i // a.shape[1]  # (x, y)


# --------------------------------------------------------------------------- renderer geometry
def test_rotation_affine_identity_is_identity():
    th = rotation_affine(torch.zeros(1), torch.zeros(1, 2), torch.ones(1))
    assert torch.allclose(th, torch.tensor([[[1.0, 0, 0], [0, 1.0, 0]]]))


def test_render_turns_counter_clockwise_and_offsets_by_frame_share():
    g = torch.Generator().manual_seed(0)
    src, m = dot_source(48, 32)  # pixel centres relative to the frame centre 31.5: (+16.5, +0.5)
    v = render(src, m, torch.tensor([math.pi / 2]), Perturbation(), 64, g)
    # counter-clockwise on the display by 90 degrees (y down): (x, y) -> (y, -x) = (+0.5, -16.5)
    x, y = peak(v.images)
    assert (x, y) == (32, 15), (x, y)
    # an offset of 25 % of the frame per axis moves the object by 16 px in x and y
    p = Perturbation(offset=0.25)
    g = torch.Generator().manual_seed(1)
    off = (torch.rand(1, 2, generator=torch.Generator().manual_seed(1)) * 2 - 1) * 0.25 * 2
    v = render(src, m, torch.zeros(1), p, 64, g)
    x, y = peak(v.images)
    ex, ey = 48 + off[0, 0].item() * 32, 32 + off[0, 1].item() * 32
    assert abs(x - ex) <= 1 and abs(y - ey) <= 1, ((x, y), (ex, ey))


def test_render_clean_view_and_black_background_match_opencv_rotation():
    img = np.zeros((64, 64, 3), np.uint8)
    cv2.rectangle(img, (20, 26), (44, 38), (200, 120, 60), -1)
    src, m = make_sources(img[None])
    v = render(
        src, m, torch.tensor([math.radians(30.0)]), Perturbation(), 64, torch.Generator().manual_seed(0), clean=True
    )
    M = cv2.getRotationMatrix2D((31.5, 31.5), 30.0, 1.0)  # OpenCV: positive = counter-clockwise on the display
    ref = cv2.warpAffine(img, M, (64, 64), flags=cv2.INTER_LINEAR)
    got = to_uint8(v.images)[0]
    assert np.abs(got.astype(int) - ref.astype(int)).mean() < 2.0  # only edge pixels differ (bilinear)
    assert torch.allclose(v.images, v.clean)


def test_photometric_perturbations_are_independent_per_image_and_seeded():
    src, m = make_sources(np.full((2, 32, 32, 3), 128, np.uint8))
    p = Perturbation(gain=0.4, noise=6.0)
    a = render(src, m, torch.zeros(2), p, 32, torch.Generator().manual_seed(3)).images
    b = render(src, m, torch.zeros(2), p, 32, torch.Generator().manual_seed(3)).images
    assert torch.equal(a, b)  # same seed, same views
    assert abs(a[0].mean() - a[1].mean()) > 1e-3  # two images, two gains


def test_gaussian_blur_matches_opencv():
    rng = np.random.default_rng(0)
    img = rng.random((1, 1, 32, 32)).astype(np.float32)
    ours = gaussian_blur(torch.from_numpy(img), torch.tensor([1.5]))[0, 0].numpy()
    ref = cv2.GaussianBlur(img[0, 0], (11, 11), 1.5, borderType=cv2.BORDER_REPLICATE)
    assert np.abs(ours - ref).max() < 2e-3


def test_sweep_families_cover_the_issue():
    fams = sweep_families()
    assert [lv for lv, _ in fams["offset"]] == ["1 %", "2 %", "5 %", "10 %", "20 %"]
    robot = fams["robot"][0][1]
    assert (robot.offset, robot.scale, robot.noise, robot.background) == (0.10, 0.15, 6.0, "texture")
    assert {"scale", "light", "white balance", "noise", "blur", "jpeg", "background", "occlusion"} <= set(fams)
    # the robot level once per test photograph: the same perturbation, only the background named
    backs = fams["robot backgrounds"]
    assert [lv for lv, _ in backs] == ["brick", "grass", "gravel", "coffee", "rocket"]
    assert all(dataclasses.replace(p, texture="") == robot and p.texture == lv for lv, p in backs)


def test_scene_backgrounds_lay_objects_on_bank_textures():
    """No object: each scene is one of the bank's textures, exactly. One opaque flat object three
    times the scene's side: it covers the whole scene at any turn and offset, so every pixel is its
    value times that scene's gain (0.6-1.3). Seeded: the same seed, the same scenes."""
    g = torch.Generator().manual_seed(0)
    bank = torch.rand(5, 3, 32, 32, generator=g)
    obj, mask = torch.full((2, 1, 16, 16), 0.5), torch.ones(2, 1, 16, 16)
    plain = scene_backgrounds(bank, obj, mask, 6, seed=1, per_scene=(0, 0))
    assert all(any(torch.equal(s, t) for t in bank) for s in plain)
    covered = scene_backgrounds(bank, obj, mask, 6, seed=1, per_scene=(1, 1), scale=(3.0, 3.0))
    assert covered.shape == (6, 3, 32, 32)
    flat = covered.flatten(1)
    assert torch.allclose(flat, flat[:, :1].expand_as(flat), atol=1e-5)  # one value per scene (grey -> 3 channels)
    gains = flat[:, 0] / 0.5
    assert ((gains >= 0.6 - 1e-5) & (gains <= 1.3 + 1e-5)).all() and gains.std() > 0.01, gains
    assert torch.equal(covered, scene_backgrounds(bank, obj, mask, 6, seed=1, per_scene=(1, 1), scale=(3.0, 3.0)))
    assert not torch.equal(plain, scene_backgrounds(bank, obj, mask, 6, seed=2, per_scene=(0, 0)))
