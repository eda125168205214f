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

"""Training under perturbation and its stages (:mod:`ros2_circlat.training.train`): a tiny centred model beats
chance where its untrained control does not; the mask-head and polar stages train what they say and
keep the estimates; ``circlat export --set`` changes inference settings only."""

import pytest
import torch

from ros2_circlat.data.perturb import Perturbation
from ros2_circlat.data.textures import EXTRA_TRAIN_TEXTURES, TRAIN_TEXTURES
from ros2_circlat.errors import CirclatError

MEASURED_TINY_E_PI = 0.0002  # E_pi 2.0e-4, median 0.52 deg (control: 0.358) on unseen shapes, this repo's CPU


def score_under(ckpt, perturbation, control=False, n=300):
    from ros2_circlat.bench.robustness import LatentMethod, poseset_pairs, untrained_like
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.procedural import make_procedural
    from ros2_circlat.metrics import angle_error_summary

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


def test_export_sets_inference_settings_and_refuses_other_keys(tiny_centred, tmp_path, capsys):
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.cli import main

    out = tmp_path / "z.pt"
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "mask_rotations=4"]) == 0
    assert load_checkpoint(out)[0].cfg.inference.mask_rotations == 4
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "mask_rotations=3"]) == 2
    assert "mask_rotations=3; use 1, 2 or 4" in capsys.readouterr().err
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "grid_radius=area"]) == 0
    assert load_checkpoint(out)[0].cfg.inference.grid_radius == "area"
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "grid_radius=max"]) == 2
    assert "grid_radius='max'; use one of rms, area" in capsys.readouterr().err
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "R=3"]) == 2
    assert "export can set mask_rotations" in capsys.readouterr().err
    # a retired experiment's setting is refused as unknown
    assert main(["export", "--checkpoint", str(tiny_centred), "--out", str(out), "--set", "zoom=4"]) == 2
    assert "zoom" in capsys.readouterr().err


def train_stage(init_from, out, train_only: str, mask_width: int, lr: float, steps: int, **extra) -> None:
    """A later training stage of the tiny centred model (``train_only`` mask or polar), on its data."""
    from conftest import tiny_centred_run

    tiny_centred_run(
        out, mask_width, init_from=str(init_from), train_only=train_only, lr=lr, steps=steps, seed=1, **extra
    )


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
    from ros2_circlat.training.train import TrainConfig, train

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
    from ros2_circlat.training.train import TrainConfig, train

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


def head_iou_on_scenes(ckpt, scenes) -> tuple[float, float]:
    """The mask head's IoU with the renderer's target mask on every view of ``scenes`` (at the head's
    resolution, p > 0.5), and the IoU of a mask that takes the whole frame (the chance level)."""
    import cv2
    import numpy as np

    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.scenes import load_scenes, read_view
    from ros2_circlat.preprocess import fit_image, to_tensor

    model, _ = load_checkpoint(ckpt)
    got, chance = [], []
    for s in load_scenes(scenes)["scenes"]:
        for v in "ab":
            rgb, _, inst = read_view(scenes, s["scene"], v)
            with torch.inference_mode():
                p = torch.sigmoid(model.encoder.mask(model.normalise(to_tensor(fit_image(rgb, model.cfg)[None]))))
            p = p[0, 0].numpy()
            truth = cv2.resize((inst == 1).astype(np.float32), p.shape[::-1], interpolation=cv2.INTER_AREA) > 0.5
            on = p > 0.5
            got.append((on & truth).sum() / max(1, (on | truth).sum()))
            chance.append(truth.mean())
    return float(np.mean(got)), float(np.mean(chance))


MEASURED_SCENES_HEAD_IOU = 0.41  # 100 steps; the first stage's head 0.0, the whole frame's IoU 0.05


def test_mask_stage_on_rendered_scenes_finds_the_target_on_an_unseen_family(tiny_centred, tmp_path):
    """``rendered_scenes``: the mask head trained on table-top scenes of the training meshes on
    procedural and structured tables finds the target on scenes it never saw (the test meshes on
    pybullet's own textures) far above chance, where the head trained on shapes on black alone does
    not; only the head moves; the section is refused outside a mask stage, before any work."""
    pytest.importorskip("pybullet")
    from ros2_circlat.checkpoint import read_checkpoint
    from ros2_circlat.data.scenes import render_scenes

    train_scenes = render_scenes(
        tmp_path / "tr", 24, 64, 64, seed=5, families=("procedural", "structured"), split="train", progress=False
    )
    test_scenes = render_scenes(
        tmp_path / "te", 16, 64, 64, seed=6, families=("pybullet",), split="test", progress=False
    )
    out = tmp_path / "scenes_head.pt"
    rendered = {"src": str(train_scenes), "share": 0.75}
    train_stage(tiny_centred, out, "mask", mask_width=12, lr=3e-3, steps=100, rendered_scenes=rendered)
    before, chance = head_iou_on_scenes(tiny_centred, test_scenes)
    after, _ = head_iou_on_scenes(out, test_scenes)
    assert after > MEASURED_SCENES_HEAD_IOU / 2 and after > 3 * chance and after > before + 0.15, (
        before,
        after,
        chance,
    )
    sd0, sd1 = read_checkpoint(tiny_centred)["state_dict"], read_checkpoint(out)["state_dict"]
    assert all(torch.equal(sd0[k], sd1[k]) for k in sd1 if not k.startswith("encoder.mask."))
    with pytest.raises(CirclatError, match="rendered_scenes trains the mask head only"):
        train_stage(tiny_centred, tmp_path / "x.pt", "polar", 12, 1e-3, 1, rendered_scenes=rendered)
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
