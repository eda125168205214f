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

import math

import numpy as np
import pytest
import torch

from ros2_circlat.angles import fold_half_pi, wrap_pi
from ros2_circlat.errors import CirclatError
from ros2_circlat.inverse import inverse_estimate
from ros2_circlat.metrics import angle_error_summary, e_2pi, e_pi
from ros2_circlat.model import (
    ForwardNetwork,
    LossWeights,
    ModelConfig,
    circular_similarity,
    forward_loss,
    parameter_count,
    shift,
    shift_matrix,
)


@pytest.mark.parametrize("R", [5, 72, 120])
def test_shift_equals_matrix_power(R):
    z = torch.randn(3, R)
    for r in [0, 1, 2, R - 1, R // 2]:
        S = shift_matrix(R, r)
        assert torch.allclose(shift(z, r), z @ S.T)
    assert torch.equal(shift(z, R), z)  # S_R is the identity
    assert torch.allclose(shift_matrix(R, R), torch.eye(R))
    a, b = 3, R - 1
    assert torch.equal(shift(shift(z, b), a), shift(z, a + b))  # S_a S_b = S_(a+b)
    assert torch.allclose(shift_matrix(R, a) @ shift_matrix(R, b), shift_matrix(R, a + b))


def brute_force_similarity(z_ref: np.ndarray, z_cur: np.ndarray) -> np.ndarray:
    """Eq. 7's similarities by explicit rolling: the reference the FFT path is tested against
    (mean-centred cosine of z_cur against every roll of z_ref)."""
    z_ref = z_ref - z_ref.mean(1, keepdims=True)
    z_cur = z_cur - z_cur.mean(1, keepdims=True)
    R = z_ref.shape[1]
    out = np.empty((z_ref.shape[0], R))
    for r in range(R):
        s = np.roll(z_ref, r, axis=1)
        out[:, r] = (s * z_cur).sum(1) / (np.linalg.norm(s, axis=1) * np.linalg.norm(z_cur, axis=1))
    return out


def test_shift_per_sample():
    z = torch.randn(4, 10)
    r = torch.tensor([0, 1, 5, 9])
    out = shift(z, r)
    for i in range(4):
        assert torch.equal(out[i], torch.roll(z[i], int(r[i])))


@pytest.mark.parametrize("R", [8, 72, 121])
def test_fft_similarity_equals_brute_force(R):
    rng = np.random.default_rng(R)
    a, b = rng.normal(size=(6, R)) + 3.0, rng.normal(size=(6, R))
    fft = circular_similarity(torch.tensor(a), torch.tensor(b)).numpy()
    assert np.allclose(fft, brute_force_similarity(a, b), atol=1e-9)


def test_inverse_recovers_exact_shift_and_subbin():
    R = 72
    rng = np.random.default_rng(0)
    z = torch.tensor(rng.normal(size=(5, R)), dtype=torch.float32)
    r = torch.tensor([0, 3, 36, 50, 71])
    res = inverse_estimate(z, shift(z, r))
    assert np.array_equal(res.shift, r.numpy())
    assert np.allclose(res.peak, 1.0, atol=1e-5)
    assert np.all(np.abs(wrap_pi(res.yaw - 2 * np.pi * r.numpy() / R)) <= 0.5 * 2 * np.pi / R)
    # a smooth latent shifted by a fractional amount: sub-bin estimate beats the integer one
    i = np.arange(R)

    def smooth(c):
        return np.exp(np.cos(2 * np.pi * (i - c) / R) * 4)

    res = inverse_estimate(smooth(10.0)[None], smooth(10.0 + 7.4)[None])
    assert res.shift[0] == 7 and abs(res.shift_subbin[0] - 7.4) < 0.15


def test_observability_is_the_self_similarity_at_small_shifts_and_zeroes_the_confidence():
    """Known values: a pure harmonic cos(2 pi f i / R) has self-similarity cos(2 pi f k / R) at shift k,
    so at R = 72 (w = 2 bins for 10 degrees) observability is the mean of cos(2 pi f k / 72), k = 1, 2."""
    from ros2_circlat.inverse import observability

    R, i = 72, np.arange(72)
    for f in (1, 3, 18):
        z = 5.0 + np.cos(2 * np.pi * f * i / R)  # the constant is centred away
        want = np.mean([np.cos(2 * np.pi * f * k / R) for k in (1, 2)])
        assert observability(z[None])[0] == pytest.approx(want, abs=1e-6)
    assert observability(np.cos(2 * np.pi * 2 * np.arange(120) / 120)[None], within_deg=10.0)[0] == pytest.approx(
        np.mean([np.cos(2 * np.pi * 2 * k / 120) for k in (1, 2, 3)]), abs=1e-6
    )  # R = 120: 3 bins in 10 degrees
    smooth = np.cos(2 * np.pi * i / R)  # observability 0.989
    rough = np.cos(2 * np.pi * 18 * i / R)  # a quarter-period harmonic: 0.5 * (0 - 1) = -0.5
    res = inverse_estimate(np.stack([smooth, rough]), np.stack([smooth, smooth]), observable_min=0.7)
    assert res.unobservable.tolist() == [False, True]
    assert res.confidence[1] == 0.0 and res.confidence[0] > 0.5
    plain = inverse_estimate(np.stack([smooth, rough]), np.stack([smooth, smooth]))  # no check: as before
    assert not plain.unobservable.any() and plain.confidence[1] > 0
    assert plain.confidence[0] == res.confidence[0] and np.array_equal(plain.yaw, res.yaw)  # the estimate stays


def test_ambiguity_flag_and_margin():
    R = 40
    i = np.arange(R)
    sym = np.cos(2 * 2 * np.pi * i / R)  # period R/2: a 180-degree symmetric latent
    res = inverse_estimate(sym[None], np.roll(sym, 5)[None])
    assert res.ambiguous[0]
    rng = np.random.default_rng(1)
    z = rng.normal(size=R)
    res = inverse_estimate(z[None], np.roll(z, 5)[None])
    assert not res.ambiguous[0] and res.margin[0] > 0.2


def test_metrics_at_known_points():
    assert e_2pi(math.pi, 0) == pytest.approx(1.0)
    assert e_pi(math.pi / 2, 0) == pytest.approx(1.0)
    assert e_pi(math.pi, 0) == pytest.approx(0.0, abs=1e-12)
    assert e_2pi(0, 0) == 0 and e_pi(0, 0) == 0
    assert e_2pi(0.1, 2 * math.pi + 0.1) == pytest.approx(0.0, abs=1e-12)
    s = angle_error_summary([0, 0, 0, 0], [0, math.pi, 0.05, -0.2])
    assert s["flip_rate"] == 0.25 and s["within_5"] == 0.5 and "unflagged_flips" not in s
    # with each estimate's half-turn flag: a flip (the second and the fourth) counts unless it was flagged
    truth, est = [0, 0, 0, 0], [0, math.pi, 0.05, 3.0]
    assert angle_error_summary(truth, est, [False] * 4)["unflagged_flips"] == 2
    assert angle_error_summary(truth, est, [True, True, False, False])["unflagged_flips"] == 1


def test_angle_wrapping():
    assert wrap_pi(math.pi) == pytest.approx(-math.pi)
    assert wrap_pi(-math.pi) == pytest.approx(-math.pi)
    assert fold_half_pi(math.pi / 2) == pytest.approx(-math.pi / 2)
    assert fold_half_pi(math.pi + 0.3) == pytest.approx(0.3)
    a = np.linspace(-10, 10, 101)
    assert np.all((wrap_pi(a) >= -math.pi) & (wrap_pi(a) < math.pi))
    assert np.all((fold_half_pi(a) >= -math.pi / 2) & (fold_half_pi(a) < math.pi / 2))


def test_paper_preset_size():
    m = ForwardNetwork(ModelConfig(R=72, image_size=128, preset="paper", batchnorm=False))
    assert 3.5e6 < parameter_count(m) < 4.1e6  # "3.8 million trainable parameters" (section 6.1)


@pytest.mark.parametrize("preset,size", [("fast", 32), ("paper", 32), ("fast", 64), ("polar", 32)])
def test_forward_shapes_and_loss(preset, size):
    cfg = ModelConfig(R=12, image_size=size, channels=3, preset=preset)
    m = ForwardNetwork(cfg)
    x, y = torch.rand(4, 3, size, size), torch.rand(4, 3, size, size)
    r = torch.tensor([0, 1, 5, 11])
    x_rec, x_rot, z = m(x, r)
    assert x_rec.shape == x.shape and x_rot.shape == x.shape and z.shape == (4, 12)
    out = forward_loss(m, x, y, r, LossWeights(lambda_shift=0.0))
    assert "shift_ce" not in out
    manual = 0.5 * ((x_rec - x) ** 2).mean() + 0.5 * ((x_rot - y) ** 2).mean()
    assert torch.allclose(out["loss"], manual)  # eq. 6
    out = forward_loss(m, x, y, r, LossWeights(lambda_shift=1.0))
    assert out["shift_ce"] > 0
    out["loss"].backward()


def test_bad_model_config_is_explained():
    with pytest.raises(CirclatError, match="preset"):
        ModelConfig(preset="huge")
    with pytest.raises(CirclatError, match="image_size"):
        ModelConfig(image_size=50)
    with pytest.raises(CirclatError, match="unknown keys"):
        ModelConfig.from_dict({"R": 8, "colour": 3})


def test_mask_rotations_4_make_the_centred_encoder_exact_under_quarter_turns():
    """mask_rotations=4 averages the mask head over the four quarter turns of its input: a quarter
    turn of the image then permutes the four inputs, so the latent is S_{R/4} of the unturned one up to
    float rounding; one pass (the head is a plain CNN, not equivariant) is off by far more."""
    torch.manual_seed(0)
    R = 24
    m = ForwardNetwork(ModelConfig(R=R, image_size=32, preset="centred", width=8, hidden=32, mask_width=8)).eval()
    m.encoder.mask.net[-1].weight.data *= 30  # a decisive (if untrained) mask: far from flat
    g = torch.Generator().manual_seed(1)
    x = torch.rand(3, 3, 32, 32, generator=g)
    x[:, :, 6:20, 9:27] += 0.8  # an off-centre object on a noisy background
    x = x.clamp(0, 1)
    rel = {}
    with torch.inference_mode():
        for n in (1, 4):
            m.cfg.inference.mask_rotations = n
            z, zq = m.encode(x), m.encode(torch.rot90(x, 1, (2, 3)))
            # a counter-clockwise quarter turn of the array; the latent turns one way or the other
            rel[n] = min(float((shift(z, s) - zq).norm() / z.norm()) for s in (R // 4, -R // 4))
    assert rel[4] < 5e-7, rel  # measured 6e-8 (float rounding of the polar grid)
    assert rel[1] > 100 * rel[4], rel  # measured 1.6e-4
    with pytest.raises(CirclatError, match="mask_rotations"):
        ModelConfig.from_dict(dict(preset="centred", mask_rotations=3))
    with pytest.raises(CirclatError, match="object-centred"):
        ModelConfig.from_dict(dict(preset="polar", mask_rotations=4))  # only the centred preset has a mask head


def test_polar_encoder_is_rotation_equivariant_by_construction():
    from ros2_circlat.data.procedural import make_procedural
    from ros2_circlat.preprocess import to_tensor

    ps = make_procedural(n_objects=4, poses=24, size=64, seed=2)
    torch.manual_seed(0)
    m = ForwardNetwork(ModelConfig(R=24, image_size=64, preset="polar", width=8, hidden=32)).eval()
    with torch.inference_mode():
        z = m.encode(to_tensor(ps.images[0]))  # 24 rotations of one object, untrained encoder
    for k in (1, 5, 12, 23):
        rel = (shift(z[:1], k) - z[k : k + 1]).norm() / z[:1].norm()
        assert rel < 0.1  # a rotation by 2 pi k / R is S_k of the latent (up to resampling)
    res = inverse_estimate(z[:1].repeat(23, 1), z[1:])
    assert np.array_equal(res.shift, np.arange(1, 24))


def test_circular_conv_wraps_the_angle_like_a_circular_pad_and_keeps_channels_last():
    import torch.nn.functional as F

    from ros2_circlat.model import _circ_conv

    torch.manual_seed(0)
    layer = _circ_conv(3, 5).eval()
    x = torch.randn(2, 3, 12, 6)
    with torch.no_grad():
        got = layer(x)
        # the reference: the literal wrap (torch's circular pad along the angle, zeros along the radius)
        want = F.relu(layer.bn(layer.conv(F.pad(x, (0, 0, 1, 1), mode="circular"))))
        # and by hand: row 0 of the output sees rows 11, 0, 1 of the input
        w = layer.conv.weight
        xp = torch.cat([x[:, :, 11:12], x[:, :, 0:2]], 2)
        row0 = F.relu(layer.bn(F.conv2d(xp, w, padding=(0, 1))))[:, :, 0]
        cl = layer.to(memory_format=torch.channels_last)(x.contiguous(memory_format=torch.channels_last))
    assert torch.equal(got, want)
    assert torch.allclose(got[:, :, 0], row0, atol=1e-6)
    assert torch.allclose(cl, want, atol=1e-5)
    # what the change was for: a channels-last input reaches the convolution channels-last (a circular
    # pad hands it a contiguous tensor, which costs the node's channels-last trace a conversion per layer)
    seen = []
    cl_format = torch.channels_last
    layer.conv.register_forward_pre_hook(lambda _m, a: seen.append(a[0].is_contiguous(memory_format=cl_format)))
    with torch.no_grad():
        layer(x.contiguous(memory_format=torch.channels_last))
    assert seen == [True]


def test_placement_search_latents_start_with_the_own_placement_and_differ_elsewhere():
    """placement_search=K: each view's latent at K grid placements about its mask's centroid and
    radius, the mask's own first (= the encoder's own latent, one pass and with mask rotations)."""
    from ros2_circlat.model import PLACEMENT_GRIDS

    assert {k: len(v) for k, v in PLACEMENT_GRIDS.items()} == {1: 1, 9: 9, 27: 27, 75: 75}
    assert all(v[0] == (0.0, 0.0, 1.0) and len(set(v)) == len(v) for v in PLACEMENT_GRIDS.values())
    torch.manual_seed(0)
    m = ForwardNetwork(ModelConfig(R=24, image_size=32, preset="centred", width=8, hidden=32, mask_width=8)).eval()
    x = torch.rand(2, 3, 32, 32, generator=torch.Generator().manual_seed(1))
    with torch.inference_mode():
        for rotations in (1, 4):
            m.cfg.inference.mask_rotations, m.cfg.inference.placement_search = rotations, 1
            own = m.encode(x)
            m.cfg.inference.placement_search = 27
            z = m.encode_latents(x)
            assert z.shape == (2, 27, 24)
            torch.testing.assert_close(z[:, 0], own, rtol=1e-5, atol=1e-6)
            assert float((z[:, 1:] - own[:, None]).norm(dim=2).min()) > 1e-3  # the other placements move
    with pytest.raises(CirclatError, match="placement_search=5; use one of 1, 9, 27, 75"):
        ModelConfig.from_dict(dict(preset="centred", placement_search=5))
    with pytest.raises(CirclatError, match="object-centred"):
        ModelConfig.from_dict(dict(preset="fast", placement_search=9))


def test_placement_search_finds_the_placements_that_agree_and_keeps_the_own_confidence():
    """Hand-built latents: of 3 reference and 4 current placements, reference placement 2 is the
    current placement 3 turned by 5 bins; every other pair is noise. The search must return shift 5
    and placements (2, 3); the confidence is the own placements' (0, 0) softmax mass within 10
    degrees of that shift, written out here."""
    R, T = 36, 0.1
    rng = np.random.default_rng(4)
    zr, zc = rng.normal(size=(1, 3, R)), rng.normal(size=(1, 4, R))
    zr[0, 2] = np.roll(zc[0, 3], -5) + 0.01 * rng.normal(size=R)  # cos(zc^3, S_5 zr^2) ~ 1
    res = inverse_estimate(zr, zc, temperature=T)
    assert res.shift[0] == 5 and res.placement.tolist() == [[2, 3]]
    assert abs(res.yaw[0] - 2 * math.pi * 5 / R) < 2 * math.pi / R / 2  # sub-bin within half a bin
    a, b = zr[0, 0] - zr[0, 0].mean(), zc[0, 0] - zc[0, 0].mean()
    cos = np.array([np.dot(b, np.roll(a, r)) for r in range(R)]) / (np.linalg.norm(a) * np.linalg.norm(b))
    p = np.exp(cos / T) / np.exp(cos / T).sum()
    # 10 deg = 1 bin; the similarities are float32 FFTs (about 4e-9 off this float64 sum on an AMD EPYC)
    assert res.confidence[0] == pytest.approx(sum(p[(5 + d) % R] for d in range(-1, 2)), abs=1e-6)
    one = inverse_estimate(zr[:, 0], zc[:, 0], temperature=T)  # 2-D latents: eq. 7 unchanged
    assert one.placement is None and one.shift[0] == int(np.argmax(cos))


def test_settings_of_retired_experiments_load_when_off_and_are_refused_when_on():
    """Checkpoints of earlier versions carry mask_refine, zoom and verify_intersect (experiments not
    kept, their code removed): switched off they load as before (the shipped default carries all
    three), switched on they are one clear error."""
    from ros2_circlat.checkpoint import read_checkpoint
    from ros2_circlat.errors import CirclatError
    from ros2_circlat.model import RETIRED_SETTINGS, ModelConfig
    from ros2_circlat.resources import default_model_path

    shipped = read_checkpoint(default_model_path())["model_config"]
    assert set(RETIRED_SETTINGS) <= set(shipped)
    cfg = ModelConfig.from_dict(shipped)
    assert not any(hasattr(cfg, k) for k in RETIRED_SETTINGS)
    for name, on in (("zoom", 4.0), ("mask_refine", 16), ("verify_intersect", True)):
        with pytest.raises(CirclatError, match=f"turns on {name}"):
            ModelConfig.from_dict({**shipped, name: on})
    with pytest.raises(CirclatError, match="not a mapping"):
        ModelConfig.from_dict("string")


def test_the_config_keeps_the_architecture_and_the_inference_settings_apart():
    """A checkpoint's config: the architecture, and ``inference`` (how it is run) nested; the flat dict
    of a checkpoint written before the split (the shipped models') reads as the same config."""
    from ros2_circlat.checkpoint import read_checkpoint
    from ros2_circlat.errors import CirclatError
    from ros2_circlat.model import INFERENCE_FIELDS, InferenceSettings, ModelConfig
    from ros2_circlat.resources import default_model_path

    shipped = read_checkpoint(default_model_path())["model_config"]
    assert "mask_rotations" in shipped and "inference" not in shipped  # written flat
    cfg = ModelConfig.from_dict(shipped)
    assert cfg.inference == InferenceSettings(**{k: shipped[k] for k in INFERENCE_FIELDS if k in shipped})
    d = cfg.to_dict()
    assert set(d["inference"]) == set(INFERENCE_FIELDS) and not set(INFERENCE_FIELDS) & set(d)
    assert ModelConfig.from_dict(d) == cfg  # nested, as checkpoints are written now
    assert ModelConfig.from_dict({**d, "mask_rotations": 4}).inference.mask_rotations == 4  # flat overrides
    other = cfg.with_inference(verify_candidates=6)
    assert other.inference.verify_candidates == 6 and cfg.inference.verify_candidates == 0  # a new config
    assert {k: v for k, v in other.to_dict().items() if k != "inference"} == {
        k: v for k, v in d.items() if k != "inference"
    }
    with pytest.raises(CirclatError, match=r"unknown keys \['rotations'\]"):
        ModelConfig.from_dict({**d, "inference": {**d["inference"], "rotations": 4}})
    with pytest.raises(CirclatError, match="needs an object-centred model"):
        ModelConfig(preset="fast", inference=InferenceSettings(mask_rotations=4))
    assert "mask_rotations 1, placement_search 1" in InferenceSettings().summary()
