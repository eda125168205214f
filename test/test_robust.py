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

"""The robustness slice: perturbation renderer, textures, the centred polar encoder's invariances,
Fourier-Mellin, the robustness bench and its scoring. References are built by hand or by OpenCV,
never by the code under test."""

import dataclasses
import math

import cv2
import numpy as np
import pytest
import torch
from conftest import COIL20, needs_coil20

from ros2_circlat.angles import wrap_pi
from ros2_circlat.bench.robustness import auroc, confidence_summary, coverage_errors
from ros2_circlat.classical import fourier_mellin
from ros2_circlat.data.perturb import (
    Perturbation,
    gaussian_blur,
    render,
    rotation_affine,
    scene_backgrounds,
    sweep_families,
    to_uint8,
)
from ros2_circlat.data.textures import (
    EXTRA_TRAIN_TEXTURES,
    TEST_TEXTURES,
    TRAIN_TEXTURES,
    make_sources,
    object_mask,
    recoloured,
    texture_bank,
)
from ros2_circlat.errors import CirclatError
from ros2_circlat.model import ForwardNetwork, ModelConfig, mask_area_radius, mask_moments, shift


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


# --------------------------------------------------------------------------- textures, masks
def test_texture_splits_are_disjoint_and_load():
    assert not set(TEST_TEXTURES) & set(TRAIN_TEXTURES)
    bank = texture_bank("test", size=64)
    assert bank.shape == (len(TEST_TEXTURES), 3, 64, 64) and 0.05 < float(bank.mean()) < 0.95


def test_recoloured_turns_the_hue_tints_grey_and_inverts_every_other_copy():
    """A colour photograph: copy 0 keeps every pixel's value (HSV V) and turns every hue by the same
    angle; copy 1 inverts the value (V -> 255 - V). A grey one (R = G = B = v): each copy maps v
    linearly between two colours (copy 1 maps 255 - v). Built from hand-made pixels, checked through
    OpenCV's HSV."""
    v = np.arange(64, 256, 3, dtype=np.uint8)  # 64 values
    red = np.zeros((1, 8, 8, 3), np.uint8)
    red[0, :, :, 0] = v.reshape(8, 8)  # hue 0, saturation 255, value v
    c0, c1 = recoloured(red, 2, seed=3)
    h0, h1 = (cv2.cvtColor(c, cv2.COLOR_RGB2HSV).astype(int) for c in (c0, c1))
    assert np.abs(h0[..., 2] - v.reshape(8, 8)).max() <= 1
    assert np.abs(h1[..., 2] - (255 - v.reshape(8, 8))).max() <= 1
    hue = h0[..., 0]
    assert hue.max() - hue.min() <= 1 and 20 <= hue[0, 0] <= 160  # one turn of 20-160 steps for all
    grey = np.repeat(v.reshape(1, 8, 8, 1), 3, 3)
    g0, g1 = recoloured(grey, 2, seed=3).astype(float)
    lo, hi = g0[0, 0], g0[-1, -1]  # v = 64 and v = 253
    t = (v.reshape(8, 8, 1).astype(float) - 64) / (253 - 64)
    assert np.abs(g0 - (lo + t * (hi - lo))).max() <= 1.5  # linear in v, per channel (uint8 rounding)
    assert np.abs(hi - lo).max() > 10  # a tint, not a constant
    assert np.abs(g1 - (g1[0, 0] + t * (g1[-1, -1] - g1[0, 0]))).max() <= 1.5  # linear in 255 - v, so in v
    assert np.array_equal(recoloured(grey, 2, seed=3), recoloured(grey, 2, seed=3))


def test_texture_bank_adds_extra_photographs_and_recoloured_copies():
    n = len(TRAIN_TEXTURES) + len(EXTRA_TRAIN_TEXTURES)
    bank = texture_bank("train", size=32, n_procedural=2, extra_photos=True, n_recoloured=2)
    assert bank.shape == (3 * n + 2, 3, 32, 32)
    plain = texture_bank("train", size=32, n_procedural=2)
    assert plain.shape[0] == len(TRAIN_TEXTURES) + 2  # the banks of earlier configs are unchanged
    assert torch.equal(plain[: len(TRAIN_TEXTURES)], bank[: len(TRAIN_TEXTURES)])
    assert torch.equal(plain[-2:], bank[-2:])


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


def test_object_mask_fills_holes_and_drops_specks():
    img = np.zeros((40, 40), np.uint8)
    cv2.circle(img, (20, 20), 10, 255, -1)
    cv2.circle(img, (20, 20), 3, 0, -1)  # a dark hole inside the object
    img[8, 32] = 255  # a speck
    m = object_mask(img)
    assert m[20, 20] == 1 and m[8, 32] == 0 and m[20, 31] == 0 and m[20, 29] == 1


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
    area.encoder.cfg.grid_radius = "area"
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
        ModelConfig(preset="centred", grid_radius="median")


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


# --------------------------------------------------------------------------- Fourier-Mellin
def test_fourier_mellin_known_rotations_with_scale_and_shift():
    import skimage.data

    obj = cv2.resize(skimage.data.astronaut(), (96, 96), interpolation=cv2.INTER_AREA)
    canvas = np.zeros((192, 192, 3), np.uint8)
    canvas[48:144, 48:144] = obj
    for deg, s, dx in ((10, 1.0, 0), (-40, 1.1, 12), (100, 0.9, -8), (170, 1.0, 5)):
        M = cv2.getRotationMatrix2D((96, 96), deg, s)
        M[:, 2] += (dx, 4)
        cur = cv2.warpAffine(canvas, M, (192, 192))
        est = math.degrees(fourier_mellin(canvas, cur))
        assert abs(math.degrees(wrap_pi(math.radians(est - deg)))) < 0.6, (deg, est)  # measured <= 0.2


# --------------------------------------------------------------------------- scoring
def test_auroc_known_values():
    assert auroc(np.array([0.9, 0.8, 0.1]), np.array([True, True, False])) == 1.0
    assert auroc(np.array([0.1, 0.9]), np.array([True, False])) == 0.0
    assert auroc(np.array([0.5, 0.5]), np.array([True, False])) == 0.5  # a tie counts half
    assert auroc(np.array([0.9, 0.3, 0.6, 0.2]), np.array([True, True, False, False])) == 0.75


def test_confidence_summary_rates_the_grasp_apart_from_the_yaw():
    # four pairs, true turn 30 deg: right (2 deg off), flipped (181 deg off: a right grasp), 8 deg and 40 deg
    # off; the flip is the most confident, the 40-degree miss the least
    alpha = np.radians([30.0, 30.0, 30.0, 30.0])
    yaw = np.radians([32.0, 211.0, 22.0, 70.0])
    conf = np.array([0.6, 0.9, 0.5, 0.1])
    s = confidence_summary(alpha, yaw, conf, peak=np.array([0.9, 0.8, 0.7, 0.6]))
    # yaw within 10 deg: pairs 0 and 2 against 1 and 3; ranks of (0.6, 0.5) among (0.9, 0.1): 2 of 4 wins
    assert s["auroc_within_10"] == 0.5
    assert s["auroc_grasp_within_10"] == 1.0  # 0, 1, 2 right as grasps, each above 0.1
    assert s["auroc_peak_within_10"] == 0.75  # 0.9 beats both, 0.7 beats 0.6 only
    # the most confident half: the flip (E_pi 0.0003) and the right one (E_pi of 2 deg: sin^2)
    sin2 = lambda deg: math.sin(math.radians(deg)) ** 2  # noqa: E731
    assert s["keep_50"]["E_pi"] == pytest.approx((sin2(1.0) + sin2(2.0)) / 2)


def test_coverage_keeps_the_most_confident():
    alpha = np.zeros(4)
    yaw = np.radians([0.0, 90.0, 0.0, 90.0])
    conf = np.array([0.9, 0.1, 0.8, 0.2])
    assert coverage_errors(alpha, yaw, conf, 0.5)["E_pi"] == 0.0
    assert coverage_errors(alpha, yaw, conf, 1.0)["E_pi"] == pytest.approx(0.5)


# --------------------------------------------------------------------------- learning under perturbation
@pytest.fixture(scope="module")
def tiny_centred(tmp_path_factory):
    """A tiny centred model trained on procedural shapes with every image offset and scaled on its own."""
    from ros2_circlat.train import TrainConfig, train

    out = tmp_path_factory.mktemp("centred") / "tiny_centred.pt"
    cfg = TrainConfig(
        data="procedural",
        procedural={"n_objects": 12, "poses": 36, "size": 32, "seed": 0},
        model={"preset": "centred", "image_size": 32, "width": 8, "hidden": 64, "mask_width": 12},
        loss={"lambda_shift": 1.0, "lambda_1": 0.1, "lambda_2": 0.1},
        perturb={"offset": 0.10, "scale": 0.15, "gain": 0.2},
        sources={"pad": 1.6},
        teacher=(0.3, 0.6),
        batch_size=32,
        lr=3e-3,
        steps=TINY_STEPS,
        eval_every=10**6,
        ckpt_every=10**6,
        out=str(out),
        seed=0,
        threads=2,
    )
    train(cfg, progress=False, log=lambda *a: None)
    return out


TINY_STEPS = 250
MEASURED_TINY_E_PI = 0.0002  # E_pi 2.0e-4, median 0.52 deg (control: 0.358) on unseen shapes, this repo's CPU


def score_under(ckpt, perturbation, control=False, n=300):
    from ros2_circlat.angles import angle_error_summary
    from ros2_circlat.bench.robustness import LatentMethod, poseset_pairs, untrained_like
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.procedural import make_procedural

    model, ck = load_checkpoint(ckpt)
    ps = make_procedural(n_objects=12, poses=36, size=32, seed=0)
    test_idx = ps.object_indices(ck["meta"]["test_objects"])
    pairs = poseset_pairs(ps, test_idx, perturbation, n, seed=7, backgrounds=None, size=64)
    est = LatentMethod(untrained_like(model) if control else model)(pairs)
    return angle_error_summary(pairs.alpha, est["subbin"])


def test_tiny_centred_model_beats_chance_under_offset_and_scale(tiny_centred):
    p = Perturbation(offset=0.10, scale=0.15)
    trained = score_under(tiny_centred, p)
    control = score_under(tiny_centred, p, control=True)
    assert trained["E_pi"] < MEASURED_TINY_E_PI * 3, trained
    assert control["E_pi"] > 0.3, control  # the design alone (untrained mask head) is near chance (0.5)
    assert trained["median_deg"] < 1.6 and trained["flip_rate"] < 0.01, trained


def test_robot_backgrounds_levels_draw_from_the_one_named_photograph(
    tiny_checkpoint, procedural_set, tmp_path, monkeypatch
):
    """Each level of "robot backgrounds" renders its pairs on one test photograph: the bank each level's
    pairs were drawn from is that photograph (its mean colour is skimage's own image's: coffee brown,
    rocket blue, brick grey), and every level is the robot level otherwise."""
    import skimage.data

    from ros2_circlat.bench import robustness

    coil = tmp_path / "coil"
    coil.mkdir()
    for k in range(2):
        cv2.imwrite(str(coil / f"obj{k + 1}__0.png"), cv2.cvtColor(procedural_set.images[k, 0], cv2.COLOR_RGB2GRAY))
    seen = []

    def recording(sources, p, n, seed, backgrounds, *rest, **kw):
        seen.append((p.texture, backgrounds))
        return real(sources, p, n, seed, backgrounds, *rest, **kw)

    real = robustness.coil_pairs
    monkeypatch.setattr(robustness, "coil_pairs", recording)
    res = robustness.run_robustness(
        {"coil20": str(coil)},
        {"tiny": str(tiny_checkpoint)},
        2,
        families=["robot backgrounds"],
        control=False,
        crops=(),
        mask_rotations=0,
        progress=False,
    )
    rows = res["datasets"]["coil20"]
    assert [(r["family"], r["level"]) for r in rows] == [("clean", "none")] + [
        ("robot backgrounds", n) for n in ("brick", "grass", "gravel", "coffee", "rocket")
    ]
    assert rows[4]["perturbation"]["texture"] == "coffee" and rows[4]["perturbation"]["offset"] == 0.10
    assert seen[0][0] == "" and seen[0][1].shape[0] == len(TEST_TEXTURES)  # clean: black, the whole bank at hand
    for name, bank in seen[1:]:
        assert bank.shape[0] == 1, name
        im = getattr(skimage.data, name)()
        im = np.repeat(im[..., None], 3, 2) if im.ndim == 2 else im
        s = min(im.shape[:2])
        y0, x0 = (im.shape[0] - s) // 2, (im.shape[1] - s) // 2
        want = im[y0 : y0 + s, x0 : x0 + s].reshape(-1, 3).mean(0) / 255  # its centre square's mean colour
        # measured within 0.0005 of it; brick, grass and gravel lie 0.027-0.033 apart
        assert np.abs(bank[0].mean((1, 2)).numpy() - want).max() < 0.002, name
    with pytest.raises(CirclatError, match="'tiles' is not one of the bench's test photographs; allowed: brick"):
        robustness.level_bank(seen[0][1], Perturbation(texture="tiles"))


def test_training_does_not_take_a_bench_photograph():
    """``perturb.texture`` names a test photograph: a training config that sets it is refused in one line."""
    from ros2_circlat.train import TrainConfig

    with pytest.raises(CirclatError, match="unknown key 'texture' in perturb; known: .*offset"):
        TrainConfig().set("perturb.texture", "brick")


def test_bench_scores_a_centred_default_also_with_mask_rotations(tiny_centred, procedural_set, tmp_path):
    """An object-centred default gets a "+ mask_rotations:=4" column (the node's test-time setting),
    scored on the same pairs."""
    from ros2_circlat.bench.robustness import run_robustness

    coil = tmp_path / "coil"
    coil.mkdir()
    for k in range(3):
        cv2.imwrite(str(coil / f"obj{k + 1}__0.png"), cv2.cvtColor(procedural_set.images[k, 0], cv2.COLOR_RGB2GRAY))

    def bench(**kw):
        kw.update(families=["clean"], control=False, crops=(), progress=False)
        res = run_robustness({"coil20": str(coil)}, {"tiny": str(tiny_centred)}, 8, **kw)
        return res["datasets"]["coil20"][0]["methods"]

    methods = bench()
    assert list(methods)[:2] == ["tiny", "tiny + mask_rotations:=4"]
    assert methods["tiny"]["subbin"] != methods["tiny + mask_rotations:=4"]["subbin"]  # another estimate, not a copy
    assert "tiny + mask_rotations:=4" not in bench(mask_rotations=0)


def test_bench_robustness_cli_writes_tables_plots_and_json(tiny_checkpoint, procedural_set, tmp_path, capsys):
    """The command end to end on COIL-named images of procedural shapes (no ../shared needed)."""
    import json

    from ros2_circlat.cli import main

    coil = tmp_path / "coil"
    coil.mkdir()
    for k in range(4):
        cv2.imwrite(str(coil / f"obj{k + 1}__0.png"), cv2.cvtColor(procedural_set.images[k, 0], cv2.COLOR_RGB2GRAY))
    out = tmp_path / "rb"
    rc = main(
        [
            "bench",
            "robustness",
            "--coil",
            str(coil),
            "--coil-objects",
            "2-4",
            "--model",
            f"tiny={tiny_checkpoint}",
            "--pairs",
            "12",
            "--families",
            "offset,robot",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert rc == 0
    res = json.loads((out / "robustness.json").read_text())
    rows = res["datasets"]["coil20"]
    assert [r["family"] for r in rows] == ["clean"] + ["offset"] * 5 + ["robot"]
    assert list(rows[0]["methods"]) == [
        "tiny",
        "tiny untrained",
        "tiny + crop:=roi (true box)",
        "tiny + crop:=mask (true mask)",
        "tiny + crop:=mask (mask +-4 px)",
        "tiny untrained + crop:=mask (mask +-4 px)",
        "polar correlation",
        "Fourier-Mellin",
        "moments",
        "polar correlation + crop:=mask (mask +-4 px)",
        "Fourier-Mellin + crop:=mask (mask +-4 px)",
    ]
    # the classical polar correlation on clean in-plane pairs about the object: exact to its 1-degree bins
    assert rows[0]["methods"]["polar correlation"]["eq7"]["median_deg"] < 0.6
    assert "confidence" in rows[-1]["methods"]["tiny"] and res["coil_objects"] == [2, 3, 4]
    for f in ("robustness.md", "sensitivity_coil20.png", "confidence_roc.png"):
        assert (out / f).is_file()
    md = (out / "robustness.md").read_text()
    assert "| robot | robot |" in md and "tiny sub-bin" in md and "AUROC confidence, grasp" in md
    assert set(rows[-1]["methods"]["tiny"]["confidence"]) >= {"auroc_within_10", "auroc_grasp_within_10"}
    assert main(["bench", "robustness", "--coil", str(coil), "--model", "bad", "--out", str(out)]) == 2
    assert "LABEL=CHECKPOINT" in capsys.readouterr().err


def test_export_sets_inference_settings_and_refuses_other_keys(tiny_centred, tmp_path, capsys):
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.cli import main

    out = tmp_path / "z.pt"
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "mask_rotations=4"]) == 0
    assert load_checkpoint(out)[0].cfg.mask_rotations == 4
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "mask_rotations=3"]) == 2
    assert "mask_rotations=3; use 1, 2 or 4" in capsys.readouterr().err
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "grid_radius=area"]) == 0
    assert load_checkpoint(out)[0].cfg.grid_radius == "area"
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "grid_radius=max"]) == 2
    assert "grid_radius='max'; use one of rms, area" in capsys.readouterr().err
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "R=3"]) == 2
    assert "export can set mask_rotations" in capsys.readouterr().err
    # a retired experiment's setting is refused as unknown
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "zoom=4"]) == 2
    assert "zoom" in capsys.readouterr().err


def test_confidence_is_the_softmax_mass_near_the_peak():
    from ros2_circlat.inverse import posterior_mass

    R = 36  # 10-degree bins: "within 10 degrees" is the peak and its two neighbours
    sim = np.zeros((2, R))
    sim[0, 5] = 1.0  # one sharp peak
    sim[1, 5] = sim[1, 23] = 1.0  # the same peak and a 180-degree rival
    e, T = math.e, 0.1
    p_peak = e**10 / (e**10 + (R - 1))
    got = posterior_mass(sim, np.array([5, 5]), temperature=T, within_deg=10.0)
    assert got[0] == pytest.approx(p_peak + 2 / (e**10 + R - 1))
    assert got[1] == pytest.approx((e**10 + 2) / (2 * e**10 + R - 2))  # about one half


def test_atomic_writes_get_ordinary_permissions(tmp_path):
    import os

    from ros2_circlat.atomic import atomic_dir, atomic_file

    old = os.umask(0o022)
    try:
        with atomic_file(tmp_path / "f.bin") as f:
            f.write(b"x")
        with atomic_dir(tmp_path / "d") as d:
            (d / "a").write_text("a")
    finally:
        os.umask(old)
    assert (tmp_path / "f.bin").stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755


@needs_coil20
def test_shipped_default_holds_under_offset_and_scale_on_unseen_real_objects():
    """models/circlat_robust.pt on COIL-20 objects it never saw (11-20), each image offset by up to
    10 % of the frame and scaled by up to 15 % on its own, test textures never involved."""
    from ros2_circlat.angles import angle_error_summary
    from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.textures import coil_sources
    from ros2_circlat.resources import default_model_path

    model, _ = load_checkpoint(default_model_path())
    srcs = coil_sources(str(COIL20), objects=list(range(11, 21)))
    pairs = coil_pairs(srcs, Perturbation(offset=0.10, scale=0.15), 60, 11, None)
    s = angle_error_summary(pairs.alpha, LatentMethod(model)(pairs)["subbin"])
    assert s["E_pi"] < 3 * MEASURED_SHIPPED_E_PI and s["flip_rate"] == 0.0, s


# measured (scripts/shipped_pairs_probe.py): stage 8 E_pi 2.1e-4, median 0.48 deg, no flip (60 pairs, seed 11;
# stage 7: 3.7e-4, stage 6: 2.7e-4, stage 5: 3.1e-4, stage 4: 3.4e-4)
MEASURED_SHIPPED_E_PI = 0.00021


@needs_coil20
def test_shipped_default_finds_unseen_real_objects_on_unseen_textures():
    """The mask head of stage 5 (configs/robust_n5_mask_scenes.yaml) on real texture photographs it never
    saw as backgrounds (the bench's test textures), COIL-20 objects 11-20: the stage-2 model scored E_pi
    0.090 on these very pairs, stage 3 0.016, stage 4 0.0145, stage 5 0.0134, stage 6 0.0167, stage 7
    0.0083, the shipped stage 8 0.0080."""
    from ros2_circlat.angles import angle_error_summary
    from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.textures import coil_sources
    from ros2_circlat.resources import default_model_path

    model, _ = load_checkpoint(default_model_path())
    srcs = coil_sources(str(COIL20), objects=list(range(11, 21)))
    pairs = coil_pairs(srcs, Perturbation(background="texture"), 100, 11, texture_bank("test"))
    s = angle_error_summary(pairs.alpha, LatentMethod(model)(pairs)["subbin"])
    assert s["E_pi"] < 3 * MEASURED_SHIPPED_TEXTURE_E_PI, s


MEASURED_SHIPPED_TEXTURE_E_PI = 0.0080  # measured (stage 8): E_pi 0.0080, median 1.06 deg, 4 flips of 100


@needs_coil20
def test_shipped_default_with_mask_rotations_4_beats_one_pass_at_the_robot_level():
    """The node's mask_rotations:=4 on the shipped default, robot level (offset, scale, light, noise,
    unseen texture photographs), unseen COIL-20 objects 11-20, 200 pairs: measured (stage 8) E_pi
    0.0400 with one pass and 0.0255 with four (the same model, the same pairs; on the bench, median of
    four seeds of 200 pairs, 0.0365 -> 0.0159, better on every seed). Until stage 7 this test drew 100
    pairs, on which stage 7 scored 0.0451 and 0.0310, stage 6 0.0510 and 0.0343, stage 5 0.0258 and
    0.0181, stage 4 0.0724 and 0.0430; stage 8 ties on those 100 (0.0471 and 0.0478, fewer flips with
    four: E_2pi 0.066 -> 0.049)."""
    import copy

    from ros2_circlat.angles import angle_error_summary
    from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.perturb import ROBOT
    from ros2_circlat.data.textures import coil_sources
    from ros2_circlat.resources import default_model_path

    model, _ = load_checkpoint(default_model_path())
    tta = copy.deepcopy(model)
    tta.cfg.mask_rotations = 4
    srcs = coil_sources(str(COIL20), objects=list(range(11, 21)))
    pairs = coil_pairs(srcs, ROBOT, 200, 0, texture_bank("test"))
    one = angle_error_summary(pairs.alpha, LatentMethod(model)(pairs)["subbin"])
    four = angle_error_summary(pairs.alpha, LatentMethod(tta)(pairs)["subbin"])
    assert four["E_pi"] < 3 * MEASURED_ROTATIONS_E_PI, (one, four)
    assert four["E_pi"] < one["E_pi"], (one, four)


MEASURED_ROTATIONS_E_PI = 0.0255  # E_pi 0.0255 (one pass: 0.0400), 200 pairs, seed 0 (stage 8)


def test_fourier_mellin_survives_flat_and_empty_images():
    flat = np.full((64, 64, 3), 77, np.uint8)  # nothing to correlate: a spurious scale must not break it
    assert math.isfinite(fourier_mellin(flat, flat))
    assert math.isfinite(fourier_mellin(np.zeros((64, 64, 3), np.uint8), flat))


def train_stage(init_from, out, train_only: str, mask_width: int, lr: float, steps: int, **extra) -> None:
    """A later training stage of the tiny centred model (``train_only`` mask or polar), on its data."""
    from ros2_circlat.train import TrainConfig, train

    model = {"preset": "centred", "image_size": 32, "width": 8, "hidden": 64, "mask_width": mask_width}
    cfg = TrainConfig(
        data="procedural",
        procedural={"n_objects": 12, "poses": 36, "size": 32, "seed": 0},
        model=model,
        perturb={"offset": 0.10, "scale": 0.15, "gain": 0.2},
        sources={"pad": 1.6},
        init_from=str(init_from),
        train_only=train_only,
        batch_size=32,
        lr=lr,
        steps=steps,
        eval_every=10**6,
        ckpt_every=10**6,
        out=str(out),
        seed=1,
        threads=2,
        **extra,
    )
    train(cfg, progress=False, log=lambda *a: None)


def test_mask_head_stage_trains_the_head_alone_and_keeps_the_estimates(tiny_centred, tmp_path):
    """``train_only: mask`` from a checkpoint, with a wider mask head: every weight outside the head
    (BatchNorm statistics included) stays bit-identical, the head is new and learns to find the
    object, and the estimates under offset and scale stay as good as the first stage's."""
    from ros2_circlat.checkpoint import read_checkpoint

    out = tmp_path / "mask_stage.pt"
    train_stage(tiny_centred, out, "mask", mask_width=16, lr=3e-3, steps=MASK_STAGE_STEPS)
    before, after = read_checkpoint(tiny_centred)["state_dict"], read_checkpoint(out)["state_dict"]
    outside = [k for k in after if not k.startswith("encoder.mask.")]
    assert outside and all(torch.equal(before[k], after[k]) for k in outside)
    assert after["encoder.mask.net.0.weight"].shape[0] == 16 != before["encoder.mask.net.0.weight"].shape[0]
    trained = score_under(out, Perturbation(offset=0.10, scale=0.15))
    assert trained["E_pi"] < MEASURED_MASK_STAGE_E_PI * 3, trained
    hist = read_checkpoint(out)["meta"]["history"][-1]
    assert hist["centre_px"] < MEASURED_MASK_STAGE_CENTRE_PX * 3, hist


def test_mask_head_stage_refuses_other_config_changes(tiny_centred, tmp_path):
    from ros2_circlat.errors import CirclatError
    from ros2_circlat.train import TrainConfig, train

    cfg = TrainConfig(
        data="procedural",
        procedural={"n_objects": 12, "poses": 36, "size": 32, "seed": 0},
        model={"preset": "centred", "image_size": 32, "width": 12, "hidden": 64, "mask_width": 16},
        perturb={"offset": 0.10},
        init_from=str(tiny_centred),
        train_only="mask",
        steps=1,
        out=str(tmp_path / "x.pt"),
    )
    with pytest.raises(CirclatError, match="differs from this one's in width"):
        train(cfg, progress=False, log=lambda *a: None)
    cfg.train_only = "decoder"
    with pytest.raises(CirclatError, match="train_only 'decoder'"):
        train(cfg, progress=False, log=lambda *a: None)
    assert not (tmp_path / "x.pt").exists()


def test_mask_stage_trains_on_cluttered_scenes_and_refuses_unknown_texture_keys(tiny_centred, tmp_path):
    """``textures: {scenes: N}`` adds N cluttered scenes of the training objects to the bank that the
    training pairs' backgrounds come from; an unknown ``textures`` key is one clear error, before any
    work."""
    from ros2_circlat.train import TrainConfig, train

    def config(textures, out):
        return TrainConfig(
            data="procedural",
            procedural={"n_objects": 12, "poses": 36, "size": 32, "seed": 0},
            model={"preset": "centred", "image_size": 32, "width": 8, "hidden": 64, "mask_width": 16},
            perturb={"offset": 0.10, "background": "texture"},
            textures=textures,
            init_from=str(tiny_centred),
            train_only="mask",
            batch_size=8,
            steps=2,
            eval_every=10**6,
            out=str(out),
            threads=2,
        )

    lines: list[str] = []
    train(config({"procedural": 2, "scenes": 6}, tmp_path / "m.pt"), progress=False, log=lines.append)
    assert any(f"{len(TRAIN_TEXTURES) + 2} textures + 6 cluttered scenes" in line for line in lines), lines
    lines.clear()
    textures = {"procedural": 2, "scenes": 6, "extra_photos": True, "recoloured": 1}
    train(config(textures, tmp_path / "m2.pt"), progress=False, log=lines.append)
    n = 2 * (len(TRAIN_TEXTURES) + len(EXTRA_TRAIN_TEXTURES)) + 2
    assert any(f"{n} textures + 6 cluttered scenes" in line for line in lines), lines
    assert (tmp_path / "m.pt").is_file()
    with pytest.raises(CirclatError, match=r"textures has unknown keys \['scene'\]; known keys"):
        train(config({"scene": 6}, tmp_path / "x.pt"), progress=False, log=lambda *a: None)
    assert not (tmp_path / "x.pt").exists()


def test_polar_stage_trains_everything_but_the_mask_head(tiny_centred, tmp_path):
    """``train_only: polar``: the mask head (weights and BatchNorm statistics) stays bit-identical,
    the polar stack learns on the masks that head predicts, and the estimates under offset and scale
    stay as good as the first stage's."""
    from ros2_circlat.checkpoint import read_checkpoint

    out = tmp_path / "polar_stage.pt"
    loss = {"lambda_shift": 1.0, "lambda_1": 0.1, "lambda_2": 0.1}
    train_stage(tiny_centred, out, "polar", mask_width=12, lr=1e-3, steps=POLAR_STAGE_STEPS, loss=loss)
    before, after = read_checkpoint(tiny_centred)["state_dict"], read_checkpoint(out)["state_dict"]
    head = [k for k in after if k.startswith("encoder.mask.")]
    assert head and all(torch.equal(before[k], after[k]) for k in head)
    assert any(k.endswith("running_mean") for k in head)
    moved = [k for k in after if k.startswith("encoder.conv.") and not torch.equal(before[k], after[k])]
    assert "encoder.conv.0.conv.weight" in moved and len(moved) > 3, moved
    trained = score_under(out, Perturbation(offset=0.10, scale=0.15))
    assert trained["E_pi"] < MEASURED_POLAR_STAGE_E_PI * 3, trained


POLAR_STAGE_STEPS = 60
# measured on this repo's CPU: E_pi 1.6e-4 (median 0.42 deg, every pair within 5 deg; the first stage: 2.0e-4)
MEASURED_POLAR_STAGE_E_PI = 0.00016


MASK_STAGE_STEPS = 250
# measured on this repo's CPU: E_pi 2.3e-4 (median 0.52 deg; the first stage: 2.0e-4), centre error 0.25 px
MEASURED_MASK_STAGE_E_PI = 0.00023
MEASURED_MASK_STAGE_CENTRE_PX = 0.25


# every preset, and the centred one with each test-time setting that changes its graph
ENCODER_PRESETS = [
    ("fast", {}),
    ("paper", {"batchnorm": True}),
    ("polar", {}),
    ("centred", {}),
    ("centred", {"mask_rotations": 4}),
    ("centred", {"placement_search": 9}),
    ("centred", {"grid_radius": "area"}),
]


def encoder_under_test(preset: str, extra: dict) -> ForwardNetwork:
    """A small untrained model of the preset, in eval mode."""
    torch.manual_seed(0)
    cfg = ModelConfig(preset=preset, R=24, image_size=32, channels=3, width=8, hidden=32, mask_width=8, **extra)
    return ForwardNetwork(cfg).eval()


@pytest.mark.parametrize(
    "preset,extra",
    ENCODER_PRESETS,
)
def test_onnx_runtime_gives_the_eager_latents_at_any_batch_size(preset, extra):
    """runtime=onnx: the encoder exported to ONNX and run by ONNX Runtime gives torch's eager latents
    (every preset, the quarter-turn mask average included), at batch sizes other than the export's."""
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    from ros2_circlat.estimator import Estimator

    net = encoder_under_test(preset, extra)
    onnx, eager = Estimator(None, model=net, runtime="onnx"), Estimator(None, model=net, trace=False)
    assert onnx.runtime == "onnx" and not onnx.traced
    assert all(p.requires_grad for p in net.parameters())  # the caller's model is left as it was
    rng = np.random.default_rng(1)
    for b in (1, 2, 5):
        imgs = list(rng.integers(0, 256, (b, 48, 40, 3), dtype=np.uint8))
        zo, ze = onnx.encode(imgs), eager.encode(imgs)
        assert zo.shape == ((b, 9, 24) if extra.get("placement_search") else (b, 24))
        np.testing.assert_allclose(zo, ze, rtol=1e-4, atol=1e-5)


def test_onnx_runtime_without_onnxruntime_is_one_clear_error(monkeypatch):
    import sys

    from ros2_circlat.estimator import Estimator

    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import onnxruntime -> ImportError
    net = ForwardNetwork(ModelConfig(preset="fast", R=24, image_size=32, channels=3, width=8, hidden=32)).eval()
    with pytest.raises(CirclatError, match="runtime=onnx needs ONNX Runtime: pip install onnxruntime onnx"):
        Estimator(None, model=net, runtime="onnx")
    with pytest.raises(CirclatError, match="runtime='tensorrt'; use one of torch, onnx"):
        Estimator(None, model=net, runtime="tensorrt")


def test_quarter_turn_is_rot90():
    from ros2_circlat.model import quarter_turn

    x = torch.arange(2 * 3 * 4 * 4, dtype=torch.float32).view(2, 3, 4, 4)
    for k in range(-4, 5):
        assert torch.equal(quarter_turn(x, k), torch.rot90(x, k, (2, 3)))
    corner = torch.zeros(1, 1, 3, 3)
    corner[0, 0, 0, 2] = 1  # top right
    assert quarter_turn(corner, 1)[0, 0, 0, 0] == 1  # a counter-clockwise quarter turn: to the top left


@pytest.mark.parametrize(
    "preset,extra",
    ENCODER_PRESETS,
)
def test_traced_encoder_gives_the_eager_latents_at_any_batch_size(preset, extra):
    from ros2_circlat.estimator import Estimator

    net = encoder_under_test(preset, extra)
    traced, eager = Estimator(None, model=net), Estimator(None, model=net, trace=False)
    assert traced.traced and not eager.traced
    assert isinstance(traced._encode, torch.jit.ScriptModule)
    assert traced.trace_variant == "trace, channels-last, frozen"  # every preset takes the fast variant
    # the caller's model is not converted: its own BatchNorms and NCHW weights stay
    assert all(p.is_contiguous() for p in net.parameters())
    assert any(isinstance(m, torch.nn.BatchNorm2d) for m in net.modules())
    rng = np.random.default_rng(1)
    for b in (1, 2, 5):  # traced with a pair; the graph serves any batch
        imgs = list(rng.integers(0, 256, (b, 48, 40, 3), dtype=np.uint8))
        zt, ze = traced.encode(imgs), eager.encode(imgs)
        assert zt.shape == ((b, 9, 24) if extra.get("placement_search") else (b, 24))
        np.testing.assert_allclose(zt, ze, rtol=1e-5, atol=1e-6)


def test_trace_falls_back_variant_by_variant(monkeypatch):
    """Where freezing fails the plain trace serves; where tracing fails too, the eager encoder (with
    a warning that names why)."""
    from ros2_circlat import estimator as est_mod

    torch.manual_seed(0)
    cfg = ModelConfig(preset="centred", R=24, image_size=32, channels=3, width=8, hidden=32, mask_width=8)
    net = ForwardNetwork(cfg).eval()

    def refuse(*a, **k):
        raise RuntimeError("freezing refused here")

    monkeypatch.setattr(torch.jit, "freeze", refuse)
    traced, variant = est_mod.traced_encoder(net)
    assert variant == "trace" and isinstance(traced, torch.jit.ScriptModule)
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        np.testing.assert_allclose(traced(x).numpy(), net.encode_latents(x).numpy(), rtol=1e-5, atol=1e-6)
    monkeypatch.setattr(torch.jit, "trace", refuse)
    with pytest.warns(UserWarning, match="TorchScript trace of the encoder failed .RuntimeError: freezing refused"):
        assert est_mod.traced_encoder(net) == (None, "eager")


def test_parallel_pair_encodes_the_halves_on_two_threads_with_the_one_batch_latents():
    """parallel_pair: a batch's second half is encoded on the helper thread while the caller encodes
    the first; the latents are the one-batch latents (to float rounding: other kernels at batch 1)."""
    import threading

    from ros2_circlat.estimator import Estimator

    torch.manual_seed(0)
    cfg = ModelConfig(preset="centred", R=24, image_size=32, channels=3, width=8, hidden=32, mask_width=8)
    net = ForwardNetwork(cfg).eval()
    one, par = Estimator(None, model=net), Estimator(None, model=net, parallel_pair=True)
    seen: list[tuple[str, int]] = []
    inner = par._encode

    def spy(x):
        seen.append((threading.current_thread().name, x.shape[0]))
        return inner(x)

    par._encode = spy
    rng = np.random.default_rng(2)
    for b in (1, 2, 3, 6):
        imgs = list(rng.integers(0, 256, (b, 48, 40, 3), dtype=np.uint8))
        seen.clear()
        np.testing.assert_allclose(par.encode(imgs), one.encode(imgs), rtol=1e-5, atol=1e-6)
        if b == 1:
            assert seen == [("MainThread", 1)]
        else:
            assert sorted(seen) == sorted([("MainThread", b // 2), ("circlat-encode_0", b - b // 2)])
    r1, r2 = par.estimate(imgs[:3], imgs[3:]), one.estimate(imgs[:3], imgs[3:])
    np.testing.assert_allclose(r1.yaw, r2.yaw, atol=1e-5)
    par.close()
    seen.clear()
    np.testing.assert_allclose(par.encode(imgs), one.encode(imgs), rtol=1e-5, atol=1e-6)
    assert seen == [("MainThread", 6)]  # closed: one batch on the caller's thread


@needs_coil20
def test_shipped_default_with_placement_search_27_beats_one_pass_at_the_robot_level():
    """The node's placement_search:=27 on the shipped default, the robot level's 100 pairs of the
    test above (unseen COIL-20 objects 11-20, unseen texture photographs): eq. 7 maximised over the
    shift and 27 grid placements of each view. Measured (stage 8) E_pi 0.0471 with one pass, 0.0077
    searched, five answers of the 100 beyond 10 degrees. On these pairs the published confidence ranks
    the searched answers only loosely (AUROC 0.853; stage 7: 0.0451, 0.0080, six wrong, AUROC 0.819;
    stage 6: 0.0510, 0.0036, three wrong, AUROC 0.526; stage 5: 0.0258, 0.0137, AUROC 0.855), so the
    count of wrong answers is what is checked."""
    from conftest import shipped_on_robot_pairs

    from ros2_circlat.angles import angle_error_summary, wrap_pi

    pairs, one, out = shipped_on_robot_pairs({"placement_search": 27})
    searched = angle_error_summary(pairs.alpha, out["subbin"])
    right = np.abs(wrap_pi(out["subbin"] - pairs.alpha)) < np.deg2rad(10)
    assert searched["E_pi"] < 3 * MEASURED_SEARCH_E_PI, (one, searched)
    assert searched["E_pi"] < 0.7 * one["E_pi"], (one, searched)
    assert (~right).sum() <= 3 * MEASURED_SEARCH_WRONG, (~right).sum()


MEASURED_SEARCH_E_PI = 0.0077  # E_pi 0.0077 (one pass: 0.0471), 100 pairs, seed 0 (stage 8)
MEASURED_SEARCH_WRONG = 5  # answers beyond 10 degrees of the 100 (scripts/shipped_pairs_probe.py)
