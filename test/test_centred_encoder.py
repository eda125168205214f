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

"""The object-centred polar encoder (preset centred, :mod:`ros2_circlat.model`): the mask's moments and
radii against known values, and the design's invariances (translation, gain) and equivariance (a
turn shifts the latent), untrained."""

import math

import cv2
import numpy as np
import pytest
import torch

from ros2_circlat.errors import CirclatError
from ros2_circlat.model import ForwardNetwork, ModelConfig, mask_area_radius, mask_moments, shift


# --------------------------------------------------------------------------- the centred encoder
@pytest.fixture(scope="module")
def centred():
    torch.manual_seed(0)
    cfg = ModelConfig(R=72, image_size=64, preset="centred", width=8, hidden=32, mask_width=8)
    return ForwardNetwork(cfg).eval()


def blob_image(dx: int = 0, dy: int = 0, gain: float = 1.0):
    img = np.zeros((64, 64, 3), np.uint8)
    cv2.ellipse(img, (30 + dx, 33 + dy), (13, 6), 20, 0, 360, (int(180 * gain), int(90 * gain), int(40 * gain)), -1)
    cv2.circle(img, (38 + dx, 30 + dy), 4, (int(250 * gain), int(250 * gain), int(250 * gain)), -1)
    return img


def encode_with_mask(model, img):
    """The latent with the true mask placing the polar grid, mean-centred as eq. 7 compares it."""
    x = torch.from_numpy(img).permute(2, 0, 1)[None].float() / 255
    m = torch.from_numpy((img.max(2) > 0).astype(np.float32))[None, None]
    with torch.no_grad():
        z = model.encoder(model.normalise(x), teacher=m, teacher_weight=1.0)
    return (z - z.mean()) / (z - z.mean()).norm()


def test_mask_moments_known_values():
    p = torch.zeros(1, 1, 4, 4)
    p[0, 0, 0, 3] = 1.0  # one pixel, top right: centre (0.75, -0.75) in [-1, 1] units, radius 0
    c, r = mask_moments(p, eps=0.0)
    assert torch.allclose(c, torch.tensor([[0.75, -0.75]])) and r.item() == pytest.approx(0.01)  # clamp floor
    p[0, 0, 3, 0] = 1.0  # and bottom left: centre 0, RMS radius sqrt(2) * 0.75
    c, r = mask_moments(p, eps=0.0)
    assert torch.allclose(c, torch.zeros(1, 2), atol=1e-6) and r.item() == pytest.approx(0.75 * math.sqrt(2))


def test_mask_area_radius_known_values_and_a_stray_blob():
    """A disc of radius 20 px on a 64 px grid (grid units: 20 / 32): the RMS radius of a uniform disc is
    its radius / sqrt(2), and the area radius is defined to agree there; a 3 x 3 px blob about 42 px
    from the disc's centre moves the RMS radius by 2.7 % and the area radius by 0.36 % (both references
    written out in numpy below)."""
    yy, xx = np.mgrid[0:64, 0:64] + 0.5
    disc = ((xx - 32) ** 2 + (yy - 32) ** 2 <= 20**2).astype(np.float64)
    p = torch.from_numpy(disc).float()[None, None]
    want = 20 / 32 / math.sqrt(2)
    assert mask_area_radius(p).item() == pytest.approx(want, rel=5e-3)
    assert mask_moments(p, eps=0.0)[1].item() == pytest.approx(want, rel=5e-3)
    blob = disc.copy()
    blob[1:4, 1:4] = 1.0
    q = torch.from_numpy(blob).float()[None, None]
    u, v = (xx - 32) / 32, (yy - 32) / 32  # grid units, the pixel centres
    cu, cv = (blob * u).sum() / blob.sum(), (blob * v).sum() / blob.sum()
    rms_ref = math.sqrt((blob * ((u - cu) ** 2 + (v - cv) ** 2)).sum() / blob.sum())
    area_ref = math.sqrt(blob.sum() * (2 / 64) ** 2 / (2 * math.pi))
    assert mask_moments(q, eps=0.0)[1].item() == pytest.approx(rms_ref, rel=1e-5)
    assert mask_area_radius(q).item() == pytest.approx(area_ref, rel=1e-5)
    assert rms_ref / mask_moments(p, eps=0.0)[1].item() == pytest.approx(1.027, abs=0.002)
    assert area_ref / mask_area_radius(p).item() == pytest.approx(math.sqrt(blob.sum() / disc.sum()), rel=1e-6)


def test_grid_radius_area_places_the_grid_by_the_mask_area_and_keeps_the_design_properties(centred):
    import copy

    area = copy.deepcopy(centred)
    area.encoder.cfg.inference.grid_radius = "area"
    x = centred.normalise(torch.from_numpy(blob_image(5, -3)).permute(2, 0, 1)[None].float() / 255)
    with torch.no_grad():
        p = torch.sigmoid(area.encoder.mask(x))
        pf, c, r = area.encoder.inference_placement(x)
        assert torch.allclose(r, mask_area_radius(p)) and torch.allclose(c, mask_moments(p)[0])
        assert not torch.allclose(area.encoder(x), centred.encoder(x))
    z0 = encode_with_mask(area, blob_image())
    for dx, dy in ((8, -6), (-10, 4)):
        assert torch.allclose(encode_with_mask(area, blob_image(dx, dy)), z0, atol=5e-4)
    img = blob_image(5, -3)
    z90 = encode_with_mask(area, np.ascontiguousarray(np.rot90(img)))
    assert torch.allclose(z90, shift(encode_with_mask(area, img), 72 // 4), atol=1e-4)
    with pytest.raises(CirclatError, match="grid_radius='median'; use one of rms, area"):
        ModelConfig.from_dict(dict(preset="centred", grid_radius="median"))


def test_centred_encoder_translation_invariant(centred):
    z0 = encode_with_mask(centred, blob_image())
    for dx, dy in ((8, -6), (-10, 4)):  # even shifts: the mask head's stride-2 grid moves with the object
        z = encode_with_mask(centred, blob_image(dx, dy))
        assert torch.allclose(z, z0, atol=5e-4), (dx, dy, float((z - z0).abs().max()))  # measured 1.1e-4


def test_centred_encoder_rotation_shifts_latent(centred):
    img = blob_image(5, -3)
    z0 = encode_with_mask(centred, img)
    z90 = encode_with_mask(centred, np.ascontiguousarray(np.rot90(img)))  # counter-clockwise on the display
    assert torch.allclose(z90, shift(z0, 72 // 4), atol=1e-4), float((z90 - shift(z0, 18)).abs().max())


def test_centred_encoder_gain_invariant(centred):
    z0 = encode_with_mask(centred, blob_image())
    z = encode_with_mask(centred, blob_image(gain=0.6))
    assert float((z - z0).abs().max()) < 1e-4  # measured 2.9e-5: uint8 rounding of the darker copy


def test_grid_jitter_moves_only_the_polar_grid_by_the_asked_amounts(centred, monkeypatch):
    """Training's ``grid_jitter_px`` / ``grid_jitter_log_radius``: each image's polar grid is placed
    with a random centre error (std in px of the input) and radius factor (std of its log); the
    centre and radius the encoder returns (the mask head's, which its losses read) stay unjittered,
    and no jitter gives the plain latent bit for bit."""
    img = np.repeat(blob_image(3, -2)[None], 400, 0)
    x = centred.normalise(torch.from_numpy(img).permute(0, 3, 1, 2).float() / 255)
    placed = []
    real = centred.encoder._polar_latent

    def spy(x, pf, centre, radius):
        placed.append((centre.clone(), radius.clone()))
        return real(x, pf, centre, radius)

    monkeypatch.setattr(centred.encoder, "_polar_latent", spy)
    with torch.no_grad():
        z0, _, c0, r0 = centred.encoder(x, aux=True)
        torch.manual_seed(3)
        z1, _, c1, r1 = centred.encoder(x, aux=True, jitter=(2.0, 0.1))
        z2 = centred.encoder(x, jitter=(0.0, 0.0))
    assert torch.equal(c0, c1) and torch.equal(r0, r1) and torch.equal(z0, z2)
    (pc0, pr0), (pc1, pr1) = placed[0], placed[1]
    assert torch.equal(pc0, c0) and torch.equal(pr0, r0)
    err_px = (pc1 - pc0) * 64 / 2
    assert err_px.std(0).tolist() == pytest.approx([2.0, 2.0], rel=0.15)
    assert float(torch.log(pr1 / pr0).std()) == pytest.approx(0.1, rel=0.15)
    assert float((z1 - z0).abs().max()) > 1e-3


def test_quarter_turn_is_rot90():
    from ros2_circlat.model import quarter_turn

    x = torch.arange(2 * 3 * 4 * 4, dtype=torch.float32).view(2, 3, 4, 4)
    for k in range(-4, 5):
        assert torch.equal(quarter_turn(x, k), torch.rot90(x, k, (2, 3)))
    corner = torch.zeros(1, 1, 3, 3)
    corner[0, 0, 0, 2] = 1  # top right
    assert quarter_turn(corner, 1)[0, 0, 0, 0] == 1  # a counter-clockwise quarter turn: to the top left
