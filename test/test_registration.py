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

"""eq. 7's candidates verified by registering the two views (ros2_circlat.registration), against
OpenCV's own rotation (an independent reference), hand-built curves and the shipped model on real
COIL-20 objects."""

import functools

import cv2
import numpy as np
import pytest
import torch
from conftest import COIL20, needs_coil20

from ros2_circlat.errors import CirclatError
from ros2_circlat.model import ModelConfig
from ros2_circlat.registration import (
    FINE,
    candidate_shifts,
    fourier_mellin_shifts,
    mask_agreement,
    register,
    shift_cosines,
    warp_onto,
)

W = 64


def smooth_pattern(seed: int = 0, size: int = W) -> np.ndarray:
    """A smooth, asymmetric grey pattern (blurred noise times an off-centre blob), float32."""
    rng = np.random.default_rng(seed)
    im = cv2.GaussianBlur(rng.random((size, size)).astype(np.float32), (0, 0), 3.0)
    yy, xx = np.mgrid[:size, :size]
    blob = np.exp(-(((xx - 0.45 * size) / (0.22 * size)) ** 2 + ((yy - 0.55 * size) / (0.16 * size)) ** 2))
    return ((im - im.mean()) / im.std() * blob).astype(np.float32)


def px_to_grid(p):
    """Pixel coordinates (x, y; OpenCV's: pixel centres at integers) -> grid_sample units."""
    return (2 * np.asarray(p, np.float64) + 1) / W - 1


def opencv_view(a: np.ndarray, centre_px, deg: float, scale: float, move_px) -> np.ndarray:
    """a turned counter-clockwise by deg about centre_px, enlarged scale times, moved by move_px:
    OpenCV's getRotationMatrix2D ("positive values mean counter-clockwise rotation")."""
    M = cv2.getRotationMatrix2D(tuple(float(v) for v in centre_px), deg, scale)
    M[:, 2] += np.asarray(move_px, np.float64)
    return cv2.warpAffine(a, M, (W, W), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def to_t(im: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(im)[None, None]


@pytest.mark.parametrize(
    "deg,scale,move", [(0.0, 1.0, (0.0, 0.0)), (37.0, 1.0, (3.0, -2.0)), (-120.0, 1.1, (-4.5, 1.5))]
)
def test_warp_onto_undoes_an_opencv_rotation_scale_and_move(deg, scale, move):
    """b = a turned by deg (counter-clockwise) about a point, scaled and moved, by OpenCV; warp_onto
    with that point in each view, the scale and the angle gives a back (interior, within bilinear
    resampling error: measured max 0.064 of a pattern peaking at 1.1, here at most 3x that; the wrong
    sense of rotation: 1.45 and 1.64)."""
    a = smooth_pattern()
    ca_px = np.array([29.0, 35.0])
    b = opencv_view(a, ca_px, deg, scale, move)
    cb_px = ca_px + np.asarray(move)  # OpenCV keeps the rotation centre fixed, then moves it
    out = warp_onto(
        to_t(b),
        torch.tensor(px_to_grid(ca_px)[None], dtype=torch.float32),
        torch.tensor(px_to_grid(cb_px)[None, None], dtype=torch.float32),
        torch.tensor([[scale]], dtype=torch.float32),
        torch.tensor([np.deg2rad(deg)], dtype=torch.float32),
    )[0, 0, 0].numpy()
    yy, xx = np.mgrid[:W, :W]
    inside = (xx - ca_px[0]) ** 2 + (yy - ca_px[1]) ** 2 < 18**2  # well inside both frames
    err = np.abs(out - a)[inside]
    assert err.max() < 0.2, err.max()
    # the wrong sense of rotation does not give a back
    wrong = warp_onto(
        to_t(b),
        torch.tensor(px_to_grid(ca_px)[None], dtype=torch.float32),
        torch.tensor(px_to_grid(cb_px)[None, None], dtype=torch.float32),
        torch.tensor([[scale]], dtype=torch.float32),
        torch.tensor([-np.deg2rad(deg)], dtype=torch.float32),
    )[0, 0, 0].numpy()
    if deg:
        assert np.abs(wrong - a)[inside].max() > 0.5


def test_register_finds_the_centre_and_scale_that_opencv_used():
    """b = a turned by 50 degrees about a point, scaled 1.05 and moved by (2.6, -1.4) px (OpenCV);
    registration with the right angle, started 2.6 / 1.4 px away from the true centre and at scale 1,
    lands within 0.3 px and 0.015 of the truth (measured: 0.1 px each way, scale 1.045, cosine 0.999);
    the fine round alone (+-1 px) cannot reach that centre."""
    a = smooth_pattern(1)
    ca_px = np.array([30.0, 33.0])
    move = np.array([2.6, -1.4])
    b = opencv_view(a, ca_px, 50.0, 1.05, move)
    ca = torch.tensor(px_to_grid(ca_px)[None], dtype=torch.float32)
    start = torch.tensor(px_to_grid(ca_px)[None], dtype=torch.float32)  # b's centre guessed at a's place
    angle = torch.tensor([np.deg2rad(50.0)], dtype=torch.float32)
    c, s, score = register(to_t(a), to_t(b), ca, start, torch.ones(1), angle)
    got_px = ((c[0].numpy() + 1) * W - 1) / 2
    assert np.abs(got_px - (ca_px + move)).max() < 0.3, got_px
    assert abs(float(s[0]) - 1.05) < 0.015, float(s[0])
    assert float(score[0]) > 0.95
    c_fine, _, _ = register(to_t(a), to_t(b), ca, start, torch.ones(1), angle, rounds=(FINE,))
    assert np.abs(((c_fine[0].numpy() + 1) * W - 1) / 2 - (ca_px + move)).max() > 1.0
    # the wrong angle registers worse than the right one (measured cosine 0.61)
    _, _, worse = register(to_t(a), to_t(b), ca, start, torch.ones(1), angle + 0.6)
    assert float(worse[0]) < float(score[0]) - 0.2


def test_shift_cosines_are_the_cosines_of_every_move_computed_one_by_one():
    """Every whole-px move of two laid views at once (FFT correlation, integral image) against numpy,
    one move at a time: the view moved by (dx, dy) with zeros coming in, and the plain cosine."""
    rng = np.random.default_rng(3)
    a = rng.normal(size=(2, 3, 12, 10)).astype(np.float32)
    laid = rng.normal(size=(2, 2, 3, 12, 10)).astype(np.float32)
    reach = 2
    got = shift_cosines(torch.from_numpy(a), torch.from_numpy(laid), reach).numpy()
    assert got.shape == (2, 2, 5, 5)
    for i in range(2):
        for j in range(2):
            for dy in range(-reach, reach + 1):
                for dx in range(-reach, reach + 1):
                    moved = np.zeros_like(laid[i, j])  # moved(u) = laid(u + (dx, dy))
                    ys, xs = slice(max(0, -dy), 12 - max(0, dy)), slice(max(0, -dx), 10 - max(0, dx))
                    yt, xt = slice(max(0, dy), 12 - max(0, -dy)), slice(max(0, dx), 10 - max(0, -dx))
                    moved[:, ys, xs] = laid[i, j][:, yt, xt]
                    want = (a[i] * moved).sum() / (np.linalg.norm(a[i]) * np.linalg.norm(moved))
                    assert abs(got[i, j, dy + reach, dx + reach] - want) < 1e-4, (i, j, dy, dx)


def test_mask_agreement_is_the_iou_of_the_masks_laid_on_each_other():
    """The ellipse of the test above, turned by 50 degrees and moved by OpenCV: laid back on view a at
    the true placement the two masks agree but for the outline's resampling (IoU > 0.9); at an angle
    90 degrees off they do not (an ellipse of axes 12 x 6 on itself turned a quarter: IoU 1/3 in the
    continuum); with a square of background in view a's mask the IoU is the ellipse's share of a's
    mask, E / (E + S) (the square has no counterpart); and the confidence is multiplied by it."""
    from ros2_circlat.inverse import estimate_from_similarity

    ellipse_a = cv2.ellipse(np.zeros((W, W), np.uint8), (30, 33), (12, 6), 0, 0, 360, 1, -1).astype(np.float32)
    ellipse_b = cv2.ellipse(np.zeros((W, W), np.uint8), (36, 29), (12, 6), -50, 0, 360, 1, -1).astype(np.float32)
    square = np.zeros((W, W), np.float32)
    square[2:14, 48:60] = 1.0

    def agree(a, deg):
        return float(
            mask_agreement(
                to_t(a),
                to_t(ellipse_b),
                torch.tensor(px_to_grid([30.0, 33.0])[None], dtype=torch.float32),
                torch.tensor(px_to_grid([36.0, 29.0])[None], dtype=torch.float32),
                torch.ones(1),
                torch.tensor([np.deg2rad(deg)], dtype=torch.float32),
            )[0]
        )

    right = agree(ellipse_a, 50.0)
    assert right > 0.9, right
    assert agree(ellipse_a, 140.0) < 0.5
    with_square = agree(np.maximum(ellipse_a, square), 50.0)
    share = ellipse_a.sum() / (ellipse_a.sum() + square.sum())
    assert with_square == pytest.approx(right * share, rel=0.05), (with_square, right, share)
    sim = np.cos(np.linspace(0, 2 * np.pi, 120, endpoint=False) - 1.0)[None] * 0.9
    plain = estimate_from_similarity(sim)
    halved = estimate_from_similarity(sim, agreement=np.array([0.5]))
    assert halved.confidence[0] == pytest.approx(0.5 * plain.confidence[0]) and halved.yaw[0] == plain.yaw[0]
    # the ellipse is half-turn symmetric: turned by 50 + 180 degrees its silhouette fits as well, and a
    # pair whose masks agree at least as well at the half turn is flagged ambiguous (the answer stands)
    assert agree(ellipse_a, 230.0) == pytest.approx(right, abs=0.03)
    assert not plain.ambiguous[0]
    for half, flagged in ((right, True), (right + 0.01, True), (right - 0.2, False)):
        r = estimate_from_similarity(sim, agreement=np.array([right]), half_turn_agreement=np.array([half]))
        assert r.ambiguous[0] == flagged and r.yaw[0] == plain.yaw[0]


def test_candidate_shifts_are_the_highest_peaks_apart():
    """Hand-built curves: peaks at 5 (0.9), 7 (0.8, within the separation of 5), 40 (0.7) and 118
    (0.6, 7 bins from 5 circularly): the candidates are 5, 40, 118 with separation 4; 5, 7, 40 with 1."""
    R = 120
    sim = torch.zeros(1, R)
    for i, v in ((5, 0.9), (7, 0.8), (40, 0.7), (118, 0.6)):
        sim[0, i] = v
    assert candidate_shifts(sim, 3, 4)[0].tolist() == [5, 40, 118]
    assert candidate_shifts(sim, 3, 1)[0].tolist() == [5, 7, 40]
    assert candidate_shifts(sim, 1, 4)[0].tolist() == [5]


def test_window_readout_takes_the_peak_within_the_window_and_reads_the_whole_curve_there():
    """A hand-built curve: its highest value at bin 50 (0.9), a lower peak at bin 10 (0.6, neighbours
    0.5 and 0.3). Without a window eq. 7 answers 50; with the window 12 +- 4 it answers 10, the
    parabola through 0.5, 0.6, 0.3 puts the sub-bin shift at 10 - 0.5 (0.5 - 0.3) / (0.5 - 1.2 + 0.3)
    = 9.75, and the confidence is the softmax mass of the whole curve within 10 degrees of bin 10."""
    from ros2_circlat.inverse import estimate_from_similarity

    R = 120
    sim = np.zeros((1, R))
    sim[0, 50], sim[0, 49], sim[0, 51] = 0.9, 0.8, 0.8
    sim[0, 10], sim[0, 9], sim[0, 11] = 0.6, 0.5, 0.3
    plain = estimate_from_similarity(sim)
    win = estimate_from_similarity(sim, window=np.array([12]), window_bins=4)
    assert plain.shift[0] == 50 and win.shift[0] == 10
    assert win.shift_subbin[0] == pytest.approx(9.75)
    p = np.exp(sim[0] / 0.1) / np.exp(sim[0] / 0.1).sum()
    assert win.confidence[0] == pytest.approx(p[10 - 3 : 10 + 4].sum())  # 10 degrees = 3 bins of 3
    narrow = estimate_from_similarity(sim, window=np.array([12]), window_bins=1)
    assert narrow.shift[0] == 11  # bins 11-13 only: the highest of them


def test_fourier_mellin_shifts_of_a_view_turned_by_opencv():
    """View b is view a turned counter-clockwise by 40 degrees about a point off the frame's centre
    (OpenCV) and moved by (3, -2) px: the masked Fourier-Mellin candidates are shift 13 (40 degrees
    / 3-degree bins = 13.3) within a bin, and the one 180 degrees away."""
    a = smooth_pattern(3)
    b = opencv_view(a, (30.0, 34.0), 40.0, 1.0, (3.0, -2.0))

    def feat(im):  # the masked image in three channels, then its mask
        return torch.from_numpy(np.stack([im, im, im, (np.abs(im) > 0.05).astype(np.float32)]))[None]

    s = fourier_mellin_shifts(feat(a), feat(b), 120)[0].tolist()
    assert abs(s[0] - 13) <= 1, s
    assert s[1] == (s[0] + 60) % 120


def test_verify_options_are_booleans_and_export_reads_true_and_false(tmp_path):
    from ros2_circlat.checkpoint import export_checkpoint, load_checkpoint
    from ros2_circlat.resources import default_model_path

    cfg = ModelConfig.from_dict(dict(preset="centred", verify_window=True))
    assert cfg.inference.verify_window  # inert until verify_candidates > 0
    with pytest.raises(CirclatError, match="verify_fourier_mellin=1; use true or false"):
        ModelConfig.from_dict(dict(preset="centred", verify_candidates=6, verify_fourier_mellin=1))
    dst = tmp_path / "v.pt"
    export_checkpoint(
        default_model_path(), dst, {"verify_candidates": "6", "verify_fourier_mellin": "true", "verify_window": "false"}
    )
    cfg = load_checkpoint(dst)[0].cfg
    inf = cfg.inference
    assert inf.verify_fourier_mellin is True and inf.verify_window is False  # bool("false") would be True
    with pytest.raises(CirclatError, match="verify_window='maybe': verify_window needs a bool"):
        export_checkpoint(default_model_path(), tmp_path / "x.pt", {"verify_candidates": "6", "verify_window": "maybe"})
    with pytest.raises(CirclatError, match="verify_agreement='yes please'"):
        export_checkpoint(default_model_path(), tmp_path / "y.pt", {"verify_agreement": "yes please"})
    with pytest.raises(CirclatError, match="verify_agreement='no'; use true or false"):
        ModelConfig.from_dict(dict(preset="centred", verify_agreement="no"))


def test_verify_candidates_is_checked_like_the_other_inference_settings():
    assert ModelConfig.from_dict(dict(preset="centred", verify_candidates=6)).inference.verify_candidates == 6
    with pytest.raises(CirclatError, match="verify_candidates=17; use 0 .off. to 16"):
        ModelConfig.from_dict(dict(preset="centred", verify_candidates=17))
    with pytest.raises(CirclatError, match="needs an object-centred model"):
        ModelConfig.from_dict(dict(preset="polar", verify_candidates=6))
    with pytest.raises(CirclatError, match="needs placement_search 1"):
        ModelConfig.from_dict(dict(preset="centred", verify_candidates=6, placement_search=27))


def test_export_sets_verify_candidates_and_the_estimator_reads_it(tmp_path):
    from ros2_circlat.checkpoint import export_checkpoint, load_checkpoint
    from ros2_circlat.estimator import Estimator
    from ros2_circlat.resources import default_model_path

    dst = tmp_path / "verify6.pt"
    export_checkpoint(default_model_path(), dst, {"verify_candidates": "6"})
    model, _ = load_checkpoint(dst)
    assert model.cfg.inference.verify_candidates == 6
    assert Estimator(dst, trace=False).cfg.inference.verify_candidates == 6
    assert Estimator(dst, trace=False, inference={"verify_candidates": 0}).cfg.inference.verify_candidates == 0
    with pytest.raises(CirclatError, match="verify_candidates"):
        Estimator(dst, trace=False, inference={"placement_search": 27})


@needs_coil20
def test_shipped_default_with_verify_candidates_6_beats_one_pass_at_the_robot_level():
    """verify_candidates:=6 on the shipped default, the robot level's 100 pairs of the placement-search
    test (unseen COIL-20 objects 11-20, unseen texture photographs, each view perturbed on its own):
    eq. 7's 6 best peaks checked by registration, the current view's grid re-placed, eq. 7 again.
    Measured: E_pi 0.0471 with one pass, 0.0015 verified (0.0017 for eq. 7 as written on the same
    latents); the published confidence ranks the answers (AUROC 0.883 for "within 10 degrees"; two
    answers of the 100 beyond 10 degrees). (On 100 pairs one answer 45 degrees off adds 0.005: the
    bench's 800 pairs are the measurement.)"""
    one, verified, as_written, au, wrong = verified_on_robot_pairs(options=False)
    assert verified["E_pi"] < 3 * MEASURED_VERIFY_E_PI, (one, verified)
    assert as_written["E_pi"] < 3 * 0.0017, as_written
    assert verified["E_pi"] < 0.3 * one["E_pi"], (one, verified)
    assert wrong <= 6 and au > 0.85, (wrong, au)


@needs_coil20
def test_verified_latents_report_where_the_winner_placed_the_current_grid():
    """A real COIL-20 object (obj11, shrunk to 56 px on a black 128 px frame), turned 40 degrees
    counter-clockwise about (60, 66) and moved by (8, -6) px by OpenCV: the winning candidate is the 40
    degrees (3-degree bins), and its registered placement (info centres, scales) puts view b's grid on
    the point of b that corresponds to view a's grid centre, M (c_a), at the same scale. Measured: 39
    degrees, 0.35 / 0.82 px off, scale 0.9997."""
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.preprocess import fit_image, to_tensor
    from ros2_circlat.registration import verified_latents
    from ros2_circlat.resources import default_model_path

    model, _ = load_checkpoint(default_model_path())
    model.eval()
    obj = cv2.imread(str(COIL20 / "obj11__0.png"), cv2.IMREAD_GRAYSCALE)
    a = np.zeros((128, 128), np.uint8)
    a[36:92, 36:92] = cv2.resize(obj, (56, 56), interpolation=cv2.INTER_AREA)
    M = cv2.getRotationMatrix2D((60.0, 66.0), 40.0, 1.0)
    M[:, 2] += (8.0, -6.0)
    b = cv2.warpAffine(a, M, (128, 128))
    x = lambda im: model.normalise(to_tensor(np.stack([fit_image(im, model.cfg)])))  # noqa: E731
    with torch.no_grad():
        _, c_a, _ = model.encoder.inference_placement(x(a))
        _, _, info = verified_latents(model.encoder, x(a), x(b), 6)
    k = int(info["chosen"][0])
    assert abs(int(info["window"][0]) * 3 - 40) <= 3
    to_px = lambda g: ((np.asarray(g, np.float64) + 1) * 128 - 1) / 2  # noqa: E731  grid units -> 128 px
    expected = M[:, :2] @ to_px(c_a[0]) + M[:, 2]
    assert np.abs(to_px(info["centres"][0, k]) - expected).max() < 2.5, (to_px(info["centres"][0, k]), expected)
    assert abs(float(info["scales"][0, k]) - 1.0) < 0.03


@functools.cache
def verified_on_robot_pairs(options: bool):
    """The shipped default with verify_candidates 6, its two options on or off, on the robot level's
    100 pairs: (one pass's summary, the published
    readout's, eq. 7 as written's, the AUROC of the confidence for "within 10 degrees" (nan when every
    answer is within), the number of answers beyond)."""
    from conftest import shipped_on_robot_pairs

    from ros2_circlat.angles import wrap_pi
    from ros2_circlat.metrics import angle_error_summary, auroc

    pairs, one, out = shipped_on_robot_pairs(
        {
            "verify_candidates": 6,
            "verify_fourier_mellin": options,
            "verify_window": options,
            "verify_agreement": True,
        }
    )
    right = np.abs(wrap_pi(out["subbin"] - pairs.alpha)) < np.deg2rad(10)
    readout, as_written = (angle_error_summary(pairs.alpha, out[k]) for k in ("subbin", "eq7"))
    au = auroc(out["confidence"], right) if (~right).any() else float("nan")
    return one, readout, as_written, au, int((~right).sum())


MEASURED_VERIFY_E_PI = 0.0015  # 100 pairs, seed 0 (one pass 0.0471); AUROC 0.883, two answers wrong


@needs_coil20
def test_fourier_mellin_candidates_and_the_window_readout_on_the_robot_level():
    """verify_candidates:=6 with its two options on the shipped default, the same 100 robot-level
    pairs as above: the masked Fourier-Mellin angle and its 180-degree turn join eq. 7's six peaks
    as candidates, and the published readout (sub-bin) is eq. 7's peak within 12 degrees of the chosen
    candidate. Measured: the constants below; eq. 7 as written on the same latents beside it."""
    one, windowed, as_written, au, wrong = verified_on_robot_pairs(options=True)
    assert windowed["E_pi"] < 3 * MEASURED_FMW_E_PI, (one, windowed)
    assert windowed["E_2pi"] < 3 * MEASURED_FMW_E_2PI, (one, windowed)
    assert as_written["E_pi"] < 3 * MEASURED_FMW_AS_WRITTEN_E_PI, as_written
    # measured: two answers beyond 10 degrees, ranked low by the confidence (AUROC 0.888)
    assert wrong <= 4 and (wrong == 0 or au > 0.85), (wrong, au)


# 100 pairs, seed 0: the readout E_pi 0.0013, E_2pi 0.0099 (one half turn, on a near half-turn-symmetric
# view), eq. 7 as written E_pi 0.0016; two answers beyond 10 degrees, AUROC 0.888.
MEASURED_FMW_E_PI = 0.0013
MEASURED_FMW_E_2PI = 0.0099
MEASURED_FMW_AS_WRITTEN_E_PI = 0.0016
