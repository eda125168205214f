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


"""Two mask heads (``mask_heads`` 2, ``circlat export --second-mask-head``): the object's logits are the
mean of both heads' logits, checked against the two models run apart; bad joins and training such a
model are refused with one line."""

import subprocess
import sys

import numpy as np
import pytest
import torch

from ros2_circlat.checkpoint import export_checkpoint, load_checkpoint, save_checkpoint
from ros2_circlat.errors import CirclatError
from ros2_circlat.estimator import Estimator
from ros2_circlat.model import ForwardNetwork, ModelConfig

TINY = {"preset": "centred", "image_size": 32, "width": 8, "hidden": 64, "mask_width": 12}


def _model(seed: int, **cfg) -> ForwardNetwork:
    torch.manual_seed(seed)
    m = ForwardNetwork(ModelConfig.from_dict({**TINY, **cfg}))
    for mod in m.modules():  # BatchNorm statistics away from the identity, so that the heads differ
        if isinstance(mod, torch.nn.BatchNorm2d):
            mod.running_mean.uniform_(-0.2, 0.2)
            mod.running_var.uniform_(0.5, 1.5)
    return m.eval()


@pytest.fixture()
def pair_of_models(tmp_path):
    a, b = tmp_path / "a.pt", tmp_path / "b.pt"
    save_checkpoint(a, _model(0))
    save_checkpoint(b, _model(1))
    return a, b


def test_joined_logits_are_the_mean_of_both_heads(pair_of_models, tmp_path):
    a, b = pair_of_models
    out = tmp_path / "joined.pt"
    export_checkpoint(a, out, second_mask_head=b)
    joined, ck = load_checkpoint(out)
    assert ck["model_config"]["mask_heads"] == 2
    ma, _ = load_checkpoint(a)
    mb, _ = load_checkpoint(b)
    x = torch.randn(3, 3, 32, 32, generator=torch.Generator().manual_seed(2))
    with torch.inference_mode():
        want = (ma.encoder.mask(x) + mb.encoder.mask(x)) / 2  # the reference: the two models apart
        got = joined.encoder.mask_logits(x)
        assert not torch.allclose(ma.encoder.mask(x), mb.encoder.mask(x), atol=1e-3)
        # the rest of the model is a's: the same latent from the same mask
        pf = torch.rand(3, 1, 32, 32, generator=torch.Generator().manual_seed(3))
        za, zj = ma.encoder.latent_from_mask(x, pf), joined.encoder.latent_from_mask(x, pf)
    torch.testing.assert_close(got, want)
    torch.testing.assert_close(zj, za)
    # the estimator runs it (traced), and its one pass differs from a's: the mask is the joined one
    rng = np.random.default_rng(0)
    imgs = list(rng.integers(0, 255, (4, 32, 32, 3), dtype=np.uint8))
    zj_e, za_e = Estimator(out).encode(imgs), Estimator(a).encode(imgs)
    assert np.isfinite(zj_e).all() and not np.allclose(zj_e, za_e, atol=1e-4)


def test_bad_joins_are_one_line(pair_of_models, tmp_path):
    a, _ = pair_of_models
    wide = tmp_path / "wide.pt"
    save_checkpoint(wide, _model(2, mask_width=16))
    with pytest.raises(CirclatError, match="mask_width differs"):
        export_checkpoint(a, tmp_path / "x.pt", second_mask_head=wide)
    joined = tmp_path / "joined.pt"
    export_checkpoint(a, joined, second_mask_head=a)
    with pytest.raises(CirclatError, match="two mask heads already"):
        export_checkpoint(joined, tmp_path / "y.pt", second_mask_head=a)
    with pytest.raises(CirclatError, match="mask_heads=2"):
        ModelConfig.from_dict({"preset": "fast", "mask_heads": 2})
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "ros2_circlat.cli",
            "export",
            "--checkpoint",
            str(a),
            "--out",
            str(tmp_path / "z.pt"),
            "--second-mask-head",
            str(wide),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "mask_width differs" in r.stderr


def test_training_refuses_two_heads(tmp_path):
    from ros2_circlat.train import TrainConfig, train

    cfg = TrainConfig(data="procedural", model={**TINY, "mask_heads": 2}, steps=1, out=str(tmp_path / "m.pt"))
    with pytest.raises(CirclatError, match="second-mask-head"):
        train(cfg, progress=False, log=lambda *a: None)


def test_a_joined_checkpoint_initialises_a_one_head_model_with_its_own_head(pair_of_models, tmp_path):
    from ros2_circlat.train import load_initial

    a, b = pair_of_models
    joined = tmp_path / "joined.pt"
    export_checkpoint(a, joined, second_mask_head=b)
    fresh = _model(5)
    load_initial(fresh, str(joined), log=lambda *a: None)
    ma, _ = load_checkpoint(a)
    for (k, v), (k2, v2) in zip(fresh.state_dict().items(), ma.state_dict().items()):
        assert k == k2 and torch.equal(v, v2), k
