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

"""How the encoder runs (:mod:`ros2_circlat.estimator`): ONNX Runtime, the traced variants and a pair's
two halves on two threads all give the eager latents, every preset."""

import numpy as np
import pytest
import torch

from ros2_circlat.errors import CirclatError
from ros2_circlat.model import ForwardNetwork, ModelConfig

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
    arch = dict(preset=preset, R=24, image_size=32, channels=3, width=8, hidden=32, mask_width=8)
    cfg = ModelConfig.from_dict({**arch, **extra})  # extra: architecture or inference settings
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


def test_object_probability_is_the_heads_map_at_the_frames_resolution(tiny_checkpoint):
    """``Estimator.object_probability`` (crop:=grabcut's seed): the frame's shape, zero where the model
    does not look (beside the centred square), and over four quarter turns exactly equivariant: the
    map of a frame turned by 90 degrees is the turned map."""
    from ros2_circlat.estimator import Estimator
    from ros2_circlat.resources import default_model_path

    est = Estimator(default_model_path())
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 255, (120, 200, 3), dtype=np.uint8)
    frame[40:80, 80:120] = (220, 40, 40)
    p = est.object_probability(frame)
    assert p.shape == (120, 200) and p.dtype == np.float32 and p.min() >= 0 and p.max() <= 1
    assert not p[:, :40].any() and not p[:, 160:].any() and p[:, 40:160].max() > 0.5
    sq = np.ascontiguousarray(frame[:, 40:160])
    turned = est.object_probability(np.ascontiguousarray(np.rot90(sq)))
    assert np.abs(turned - np.rot90(est.object_probability(sq))).max() < 1e-4
    with pytest.raises(CirclatError, match="no mask head"):
        Estimator(tiny_checkpoint).object_probability(frame)
    # crop:=grabcut's seed (the node's grabcut_seed): "model" is the estimating model's own head, or
    # none (the frame's centre) for a model without one; a checkpoint without a head is refused
    from ros2_circlat.estimator import grabcut_seed

    assert grabcut_seed("model", Estimator(tiny_checkpoint)) is None
    assert np.array_equal(grabcut_seed("model", est)(frame), p)
    with pytest.raises(CirclatError, match="grabcut_seed .* no mask head"):
        grabcut_seed(str(tiny_checkpoint))
