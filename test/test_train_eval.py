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

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from ros2_circlat.checkpoint import load_checkpoint, read_checkpoint, save_checkpoint
from ros2_circlat.cli import main
from ros2_circlat.data.procedural import make_procedural
from ros2_circlat.errors import CirclatError
from ros2_circlat.estimator import Estimator
from ros2_circlat.training.evaluate import evaluate_checkpoint


def test_tiny_model_beats_chance_on_unseen_shapes(tiny_checkpoint):
    ps = make_procedural(n_objects=12, poses=36, size=32, seed=0)
    row = evaluate_checkpoint(tiny_checkpoint, ps, "test", n_forward=32)
    assert set(row["objects"]).isdisjoint(load_checkpoint(tiny_checkpoint)[1]["meta"]["train_objects"])
    # measured here: eq. 7 E_2pi 0.0112, E_pi 0.0109, MSE x 0.041, SSIM x^a 0.21 (chance: 1/3 and 0.5)
    assert row["E_pi"] < 0.035 and row["E_2pi"] < 0.035, row  # about 3x the measured values
    assert 0 < row["mse_rec"] < 0.12 and row["ssim_rot"] > 0.07


def test_checkpoint_round_trip_is_identical(tiny_checkpoint, tmp_path):
    model, ck = load_checkpoint(tiny_checkpoint)
    x = torch.rand(3, 3, 32, 32)
    save_checkpoint(tmp_path / "copy.pt", model, ck["train_config"], ck["step"], meta=ck["meta"])
    again, _ = load_checkpoint(tmp_path / "copy.pt")
    with torch.inference_mode():
        for a, b in zip(model(x, 2), again(x, 2)):
            assert torch.equal(a, b)
    assert not list(tmp_path.glob(".*tmp"))  # atomic write leaves no temporary behind


def test_encoder_only_export_gives_the_same_latents_and_refuses_the_forward_network(tiny_checkpoint, tmp_path, capsys):
    from ros2_circlat.model import ForwardNetwork
    from ros2_circlat.training.train import load_initial

    out = tmp_path / "enc.pt"
    assert main(["export", "--checkpoint", str(tiny_checkpoint), "--out", str(out), "--encoder-only"]) == 0
    full, _ = load_checkpoint(tiny_checkpoint)
    enc, ck = load_checkpoint(out)
    assert ck["encoder_only"] and not any(k.startswith("decoder.") for k in ck["state_dict"])
    n_dec = sum(p.numel() for p in full.decoder.parameters())
    assert n_dec > 0 and out.stat().st_size < tiny_checkpoint.stat().st_size - 4 * n_dec + 4096
    x = torch.rand(3, 3, 32, 32)
    with torch.inference_mode():
        assert torch.equal(full.encode(x), enc.encode(x))
        with pytest.raises(CirclatError, match="encoder-only"):
            enc(x, 2)
    assert not enc.has_decoder and full.has_decoder
    with pytest.raises(CirclatError, match="encoder-only export has no decoder"):
        load_initial(ForwardNetwork(full.cfg), str(out))
    again = tmp_path / "again.pt"  # exporting an encoder-only file again keeps it encoder-only
    assert main(["export", "--checkpoint", str(out), "--out", str(again), "--half"]) == 0
    assert read_checkpoint(again)["encoder_only"]
    ps = make_procedural(n_objects=12, poses=36, size=32, seed=0)
    dst = tmp_path / "ps"
    ps.save(dst)
    assert main(["evaluate", "--checkpoint", str(out), "--data", str(dst), "--objects", "all"]) == 0
    assert "E_pi" in capsys.readouterr().out


def test_estimator_accepts_any_image_size(tiny_checkpoint):
    est = Estimator(tiny_checkpoint)
    ps = make_procedural(n_objects=12, poses=36, size=64, seed=0)
    o = ps.object_indices(load_checkpoint(tiny_checkpoint)[1]["meta"]["test_objects"])[0]
    res = est.estimate([ps.images[o, 0], ps.images[o, 0][:, :, 0]], [ps.images[o, 9], ps.images[o, 9][:, :, 0]])
    assert abs(np.degrees(res.yaw[0]) - 90) < 15


class Pickled:
    """A class of no library: torch.load(weights_only=True) refuses to build it."""


def test_bad_checkpoint_is_explained(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(CirclatError, match="bad.pt"):
        load_checkpoint(bad)
    with pytest.raises(CirclatError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt")
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(CirclatError, match=r"is empty \(0 bytes\)"):
        load_checkpoint(empty)
    import torch

    pickled = tmp_path / "pickled.pt"  # a pickle of a class weights_only refuses: never advise loading it
    torch.save({"format": "ros2_circlat/checkpoint-1", "thing": Pickled()}, pickled)
    with pytest.raises(CirclatError) as e:
        load_checkpoint(pickled)
    assert "Pickled" in str(e.value) and "could run code" in str(e.value) and "weights_only" not in str(e.value)


def test_cli_train_then_evaluate(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "data: procedural\nprocedural: {n_objects: 8, poses: 24, size: 32, seed: 1, k_folds: 4}\n"
        "model: {image_size: 32, width: 8, hidden: 64}\nloss: {lambda_shift: 1.0}\n"
        f"steps: 40\nbatch_size: 16\neval_every: 20\nckpt_every: 20\nout: {tmp_path / 'm.pt'}\n"
    )
    assert main(["train", "--config", str(cfg), "--quiet"]) == 0
    assert main(["train", "--config", str(cfg), "--quiet", "--resume", "--set", "steps=60"]) == 0
    assert load_checkpoint(tmp_path / "m.pt")[1]["step"] == 60
    assert (
        main(
            [
                "data",
                "procedural",
                str(tmp_path / "ds"),
                "--objects",
                "8",
                "--poses",
                "24",
                "--size",
                "32",
                "--seed",
                "1",
            ]
        )
        == 0
    )
    capsys.readouterr()
    rc = main(
        [
            "evaluate",
            "--checkpoint",
            str(tmp_path / "m.pt"),
            "--checkpoint",
            str(tmp_path / "m.pt"),
            "--data",
            str(tmp_path / "ds"),
            "--json",
            str(tmp_path / "r.json"),
            "--plots",
            str(tmp_path / "plots"),
            "--n-forward",
            "16",
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "| Mean |" in out and "E_2pi" in out and "SSIM x^a" in out
    res = json.loads((tmp_path / "r.json").read_text())
    assert len(res["rows"]) == 2 and 0 <= res["mean"]["E_pi"] <= 1
    assert {p.name.split("_")[0] for p in (tmp_path / "plots").glob("*.png")} == {"loss", "errors", "latent"}


def test_cli_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "bad.yaml").write_text("steps: [1,\n")
    assert main(["train", "--config", str(tmp_path / "bad.yaml")]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "Traceback" not in err
    (tmp_path / "unk.yaml").write_text("stepz: 3\n")
    assert main(["train", "--config", str(tmp_path / "unk.yaml")]) == 2
    assert "stepz" in capsys.readouterr().err


@pytest.mark.parametrize(
    "override,named",
    [
        ("foo.bar=1", "unknown setting 'foo'"),
        ("steps=abc", "steps takes an int"),
        ("loss.lambda_shfit=1", "unknown key 'lambda_shfit' in loss"),
        ("procedural.sede=1", "unknown key 'sede'"),
        ("augment.jiter=0.5", "unknown key 'jiter' in augment"),
        ("model=3", "model takes a dict"),
        ("steps", "write KEY=VALUE"),
        ("lr.x=1", "'lr' has no keys"),
        ("perturb=robot", "preset 'train'"),
        ("model.batchnorm=maybe", "batchnorm takes a bool"),
        ("precision=fp16", "precision 'fp16': use fp32 or bf16"),
        ("train_only=decoder", "train_only 'decoder'"),
        ("train_only=mask", "train_only: mask needs model.preset centred"),
        ("train_only=polar", "train_only: polar needs model.preset centred"),
        ("textures.photos=3", "unknown key 'photos' in textures"),
    ],
)
def test_config_mistakes_are_one_line_naming_the_key(override, named, tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("data: procedural\nsteps: 1\n")
    assert main(["train", "--config", str(cfg), "--quiet", "--set", override, "--out", str(tmp_path / "m.pt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("circlat: error:") and named in err[0], err
    assert not (tmp_path / "m.pt").exists()


@pytest.mark.parametrize(
    "body,named",
    [
        ("loss: {lambda_shfit: 1}\n", "lambda_shfit"),
        ("procedural: {sede: 1}\n", "sede"),
        ("augment: {jiter: 0.5}\n", "jiter"),
        ("stepz: 3\n", "stepz"),
        ("model: {R: many}\n", "model.R takes an int"),
    ],
)
def test_nested_config_typos_in_the_file_are_refused(body, named, tmp_path):
    from ros2_circlat.training.train import TrainConfig

    cfg = tmp_path / "c.yaml"
    cfg.write_text("data: procedural\n" + body)
    with pytest.raises(CirclatError, match=named):
        TrainConfig.from_yaml(cfg)


def test_shipped_configs_load_and_paper_configs_are_the_papers_model():
    from ros2_circlat.model import ModelConfig
    from ros2_circlat.training.train import TrainConfig

    root = Path(__file__).resolve().parents[1]
    files = sorted((root / "train_configs").glob("**/*.yaml"))
    assert len(files) >= 20  # the top-level configs and the default's steps in train_configs/circlat_robust/
    for f in files:
        cfg = TrainConfig.from_yaml(f)
        ModelConfig.from_dict(cfg.model)  # architecture and inference settings, as training builds them
        if f.stem.endswith("_paper"):
            assert cfg.model["preset"] == "paper" and cfg.model.get("batchnorm", False) is False, f
            assert cfg.loss.get("lambda_shift", 0.0) == 0.0, f  # eq. 6 alone
    assert ModelConfig().batchnorm is False  # the paper's Keras model had none


def eq7_literal(z_ref: torch.Tensor, z_cur: torch.Tensor) -> float:
    """Eq. 7 written out: the shift r whose S_r (eq. 1, the permutation matrix to the power r) best
    aligns the reference latent with the current one by plain cosine; alpha = 2 pi r / R (eq. 2)."""
    from ros2_circlat.model import shift_matrix

    R = z_ref.shape[0]
    zr, zc = z_ref.double(), z_cur.double()
    cos = [float(torch.nn.functional.cosine_similarity(shift_matrix(R, r).double() @ zr, zc, dim=0)) for r in range(R)]
    return 2 * np.pi * int(np.argmax(cos)) / R


def test_evaluate_reports_eq7_as_written_against_a_literal_reference():
    from ros2_circlat.angles import wrap_pi
    from ros2_circlat.training.evaluate import inverse_on_pairs

    g = torch.Generator().manual_seed(3)
    R, poses = 24, 24
    lat = torch.randn(2, poses, R, generator=g).double()
    lat[0] += 3.0  # a common offset: plain cosine and mean-centred cosine now disagree often
    oi = np.array([0, 0, 1, 1, 0, 1, 0, 1])
    p = np.array([0, 5, 3, 7, 11, 2, 20, 13])
    s = np.array([1, 4, 9, 0, 17, 23, 6, 12])
    alpha, eq7, _subbin, _ = inverse_on_pairs(lat.numpy(), p, s, oi, poses)
    want = [eq7_literal(lat[o, a], lat[o, (a + b) % poses]) for o, a, b in zip(oi, p, s)]
    assert np.allclose(wrap_pi(eq7 - np.array(want)), 0.0)
    assert np.allclose(alpha, 2 * np.pi * s / poses)
    # and on a latent that is exactly a shifted copy, every readout gives the true shift
    z = torch.randn(R, generator=g).double()
    shifted = torch.stack([torch.roll(z, k) for k in range(R)])[None]
    a2, e2, sb2, _ = inverse_on_pairs(shifted.numpy(), np.zeros(R, int), np.arange(R), np.zeros(R, int), R)
    assert np.allclose(wrap_pi(e2 - a2), 0) and np.allclose(wrap_pi(sb2 - a2), 0, atol=1e-9)


def test_evaluate_rows_carry_subbin_and_the_untrained_control(tmp_path):
    from ros2_circlat.checkpoint import save_checkpoint
    from ros2_circlat.model import ForwardNetwork, ModelConfig
    from ros2_circlat.training.evaluate import COLUMNS, evaluate_checkpoint

    ps = make_procedural(n_objects=4, poses=36, size=32, seed=0, k_folds=2)
    torch.manual_seed(0)
    m = ForwardNetwork(ModelConfig(R=36, image_size=32, preset="polar", width=8, hidden=64)).eval()
    save_checkpoint(tmp_path / "p.pt", m, {"every_rot": 6}, meta={"test_objects": list(ps.objects)})
    row = evaluate_checkpoint(tmp_path / "p.pt", ps, "all", n_forward=0)
    assert {"E_2pi", "E_pi", "subbin_E_pi", "untrained_E_2pi", "untrained_E_pi"} <= set(row)
    # the saved model is itself the untrained control (same seed 0): the two columns agree exactly
    assert row["untrained_E_pi"] == row["E_pi"] and row["untrained_E_2pi"] == row["E_2pi"]
    assert dict(COLUMNS)["E_pi"] == "E_pi (eq. 7)"


def test_evaluate_names_objects_that_render_no_shape_and_scores_without_them(tmp_path):
    """One object of four is blanked out (an empty render, as pybullet gives for a broken mesh): the
    row names it, and the "without" columns are eq. 7's errors over the other three objects' pairs,
    recomputed here from the per-object rows (equal pair counts per object, so a plain mean)."""
    from ros2_circlat.checkpoint import save_checkpoint
    from ros2_circlat.data.poseset import PoseSet
    from ros2_circlat.model import ForwardNetwork, ModelConfig
    from ros2_circlat.training.evaluate import evaluate_checkpoint

    ps = make_procedural(n_objects=4, poses=36, size=32, seed=0, k_folds=2)
    images = ps.images.copy()
    images[2] = 0
    ps = PoseSet(images, list(ps.objects), ps.name, ps.folds)
    torch.manual_seed(0)
    m = ForwardNetwork(ModelConfig(R=36, image_size=32, preset="polar", width=8, hidden=64)).eval()
    save_checkpoint(tmp_path / "p.pt", m, {"every_rot": 6}, meta={"test_objects": list(ps.objects)})
    row = evaluate_checkpoint(tmp_path / "p.pt", ps, "all", n_forward=0)
    blank = ps.objects[2]
    assert list(row["degenerate_objects"]) == [blank] and "foreground 0 px" in row["degenerate_objects"][blank]
    rest = [e for n, e in row["per_object"].items() if n != blank]
    assert row["usable_E_pi"] == pytest.approx(np.mean([e["E_pi"] for e in rest]))
    assert row["usable_E_2pi"] == pytest.approx(np.mean([e["E_2pi"] for e in rest]))


def test_eq6_alone_the_papers_loss_learns():
    """lambda_shift 0: eq. 6 (reconstruction of x and x^alpha) is the only training signal."""
    from ros2_circlat.training.train import TrainConfig, train

    ps = make_procedural(n_objects=12, poses=36, size=32, seed=0)
    out = Path(__import__("tempfile").mkdtemp()) / "eq6.pt"
    cfg = TrainConfig(
        data="procedural",
        procedural={"n_objects": 12, "poses": 36, "size": 32, "seed": 0},
        model={"image_size": 32, "width": 16, "hidden": 128},
        loss={"lambda_shift": 0.0},
        batch_size=32,
        lr=2e-3,
        steps=400,
        eval_every=400,
        ckpt_every=400,
        out=str(out),
        seed=0,
    )
    train(cfg, progress=False, log=lambda *a: None)
    row = evaluate_checkpoint(out, ps, "test", n_forward=0)
    # measured here: eq. 7 E_2pi 0.0037, E_pi 0.0351 after 400 steps (chance 1/3 and 1/2)
    assert row["E_2pi"] < 0.011 and row["E_pi"] < 0.1, row


def test_forward_metrics_of_a_perfect_prediction_are_mse_0_ssim_1():
    from ros2_circlat.data.poseset import PoseSet
    from ros2_circlat.model import ModelConfig
    from ros2_circlat.training.evaluate import forward_metrics

    img = make_procedural(n_objects=4, poses=1, size=32, seed=1, k_folds=2).images[0, 0]
    ps = PoseSet(np.repeat(img[None, None], 8, axis=1), ["o"], "same", [], {})  # every pose the same image

    class Perfect(torch.nn.Module):  # x~ = x and x~^alpha = x^alpha (here equal to x)
        cfg = ModelConfig(R=8, image_size=32)

        def __init__(self):
            super().__init__()
            self.w = torch.nn.Parameter(torch.zeros(1))

        def forward(self, x, r):
            return x, x, torch.zeros(len(x), 8)

    o, p, s = np.zeros(6, int), np.arange(6), np.arange(1, 7)
    m = forward_metrics(Perfect(), ps, o, p, s, n=6)
    assert m == {"mse_rec": 0.0, "ssim_rec": 1.0, "mse_rot": 0.0, "ssim_rot": 1.0}


def test_default_coil100_map_is_the_published_24_objects():
    from ros2_circlat.data.coil import load_canonical_map

    m = load_canonical_map(None, "angle")
    assert len(m) == 24 and m["obj5"] == 0.0 and m["obj10"] == 165.0 and m["obj16"] == 35.0
    assert load_canonical_map(None, "index") is None  # COIL-20 processed: the first pose is canonical


def test_polar_sign_reverses_the_direction_of_the_latent_shift():
    import cv2

    from ros2_circlat.angles import wrap_pi
    from ros2_circlat.estimator import Estimator
    from ros2_circlat.model import ForwardNetwork, ModelConfig

    img = np.zeros((64, 64, 3), np.uint8)
    cv2.fillPoly(
        img,
        [np.array([[20, 24], [44, 24], [44, 18], [54, 32], [44, 46], [44, 40], [20, 40]], np.int32)],
        (220, 200, 90),
    )
    turned = cv2.warpAffine(img, cv2.getRotationMatrix2D((31.5, 31.5), 60.0, 1.0), (64, 64))  # 60 deg CCW
    got = {}
    for sign in (1, -1):
        torch.manual_seed(0)
        m = ForwardNetwork(ModelConfig(R=72, image_size=64, preset="polar", width=8, hidden=64, polar_sign=sign))
        got[sign] = float(Estimator(None, model=m.eval()).estimate([img], [turned]).yaw[0])
    # untrained and exact by construction: +60 deg with polar_sign 1, -60 deg with -1 (5 deg bins)
    assert abs(np.degrees(wrap_pi(got[1] - np.radians(60)))) < 5.0, np.degrees(got[1])
    assert abs(np.degrees(wrap_pi(got[-1] + np.radians(60)))) < 5.0, np.degrees(got[-1])


def test_model_R_different_from_the_pose_count_is_one_line(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "data: procedural\nprocedural: {n_objects: 6, poses: 36, size: 32, seed: 0}\n"
        "model: {R: 72, image_size: 32}\nsteps: 1\n"
    )
    assert main(["train", "--config", str(cfg), "--quiet", "--out", str(tmp_path / "m.pt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "model R=72" in err[0] and "36 poses" in err[0] and "set model.R to 36" in err[0]


DDP_CONFIG = """
data: procedural
procedural: {n_objects: 12, poses: 36, size: 32, seed: 0, k_folds: 4}
model: {preset: fast, image_size: 32, width: 8, hidden: 64}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
batch_size: 16
lr: 0.002
steps: 6
eval_every: 1
ckpt_every: 100
threads: 1
"""


def test_torchrun_two_cpu_ranks_train_one_model(tmp_path):
    """`circlat train` under torchrun with 2 gloo ranks on the CPU: rank 0's first loss is the
    single-process first loss (same weights, same pairs), both ranks end with identical weights, the
    loss stays within 5 % of a single-process run (measured: 1.3 %), only rank 0 writes, and the
    checkpoint resumes in one process (another world size)."""
    import subprocess
    import sys

    from ros2_circlat.checkpoint import read_checkpoint

    cfg = tmp_path / "ddp.yaml"
    cfg.write_text(DDP_CONFIG)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    two, one = tmp_path / "two.pt", tmp_path / "one.pt"

    def train(out, *extra, launcher=()):
        cmd = [sys.executable, "-m", *launcher, "ros2_circlat.cli", "train", "--config", str(cfg), "--out", str(out)]
        return subprocess.run(
            [*cmd, *extra, "--quiet"], capture_output=True, text=True, timeout=240, env=env, cwd=tmp_path
        )

    ddp = ("torch.distributed.run", "--standalone", "--nproc_per_node", "2", "-m")
    run = train(two, launcher=ddp)
    if run.returncode != 0 and "(SIGABRT)" in run.stderr:
        # once in about 30 full-suite runs (2026-12-18) a gloo rank aborted in C++ (SIGABRT) while the
        # same test alone passed: one more try; a Python error in a rank (exit code 1) fails at once
        run = train(two, launcher=ddp)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "distributed: 2 ranks (gloo), batch 16 per rank = 32 pairs per step" in run.stdout
    assert "distributed: all 2 ranks hold identical weights" in run.stdout
    assert run.stdout.count(f"wrote {two}") == 1
    single = train(one)
    assert single.returncode == 0, single.stderr[-2000:]
    h2, h1 = (read_checkpoint(p)["meta"]["history"] for p in (two, one))
    assert h2[0]["loss"] == pytest.approx(h1[0]["loss"], rel=1e-6)
    assert h2[-1]["loss"] == pytest.approx(h1[-1]["loss"], rel=0.05)
    assert read_checkpoint(two)["meta"]["world_size"] == 2
    resumed = train(two, "--set", "steps=8", "--resume")
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    ck = read_checkpoint(two)
    assert (
        ck["step"] == 8
        and ck["meta"]["world_size"] == 1
        and [h["step"] for h in ck["meta"]["history"]] == list(range(1, 9))
    )


def test_per_object_errors_name_the_objects_that_carry_the_mean():
    """Hand-made estimates: object "box" exact, "can" (a body of revolution) answered at random and
    flagged ambiguous half the time, "cup" one 90-degree error; known E_pi, flips and shares."""
    from ros2_circlat.training.evaluate import per_object, per_object_table

    oi = np.array([0, 0, 1, 1, 2, 2])
    alpha = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    eq7 = alpha + np.array([0.0, 0.0, np.pi, np.pi / 2, 0.0, np.pi / 2])
    amb = np.array([False, False, True, False, False, False])
    got = per_object(["box", "can", "cup"], oi, alpha, eq7, amb)
    assert got["box"]["E_pi"] == 0.0 and got["box"]["share_E_pi"] == 0.0
    assert got["can"]["E_pi"] == pytest.approx(0.5) and got["can"]["flip_rate"] == 0.5
    assert got["can"]["ambiguous_rate"] == 0.5 and got["can"]["E_2pi"] == pytest.approx((1 + 0.25) / 2)
    assert got["cup"]["E_pi"] == pytest.approx(0.5) and got["can"]["share_E_pi"] == pytest.approx(0.5)
    table = per_object_table({"label": "N5", "per_object": got}).splitlines()
    assert table[0] == "N5: per object (eq. 7), worst 3 of 3" and table[-1].startswith("| box | 0.0000 | 0.0000")


def test_estimator_warm_up_changes_nothing(tiny_checkpoint, procedural_set):
    """The node warms its estimator up at configure (so the first pairs are not dropped while torch
    initialises); warming up must leave every estimate as it was (eval mode, no state)."""
    a, b = procedural_set.images[0, 0], procedural_set.images[0, 5]
    cold = Estimator(tiny_checkpoint).estimate([a], [b])
    est = Estimator(tiny_checkpoint)
    est.warm_up()
    warm = est.estimate([a], [b])
    assert np.array_equal(cold.yaw, warm.yaw) and np.array_equal(cold.confidence, warm.confidence)
    assert not est.model.training


def test_validation_split_is_held_out_of_training_and_named_in_the_log(tmp_path):
    """val_objects N holds N training objects out (never trained on, never test objects) and the log
    says "val"; val_objects 0 evaluates on the test objects and the log and checkpoint say so."""
    from ros2_circlat.training.train import TrainConfig, train

    metas, logs = {}, {}
    for n in (0, 2):
        out = tmp_path / f"v{n}.pt"
        lines: list[str] = []
        cfg = TrainConfig(
            data="procedural",
            procedural={"n_objects": 12, "poses": 12, "size": 32, "seed": 0},
            model={"image_size": 32, "width": 8, "hidden": 32},
            batch_size=8,
            steps=4,
            eval_every=4,
            ckpt_every=4,
            val_objects=n,
            out=str(out),
        )
        train(cfg, progress=False, log=lines.append)
        metas[n], logs[n] = load_checkpoint(out)[1]["meta"], "\n".join(lines)
    m0, m2 = metas[0], metas[2]
    assert m0["validated_on"] == "test objects (val_objects 0)" and m0["val_objects"] == m0["test_objects"]
    assert "no validation split (val_objects 0)" in logs[0]
    assert m2["validated_on"] == "held-out training objects" and len(m2["val_objects"]) == 2
    assert not set(m2["val_objects"]) & (set(m2["train_objects"]) | set(m2["test_objects"]))
    assert set(m2["val_objects"]) | set(m2["train_objects"]) == set(m0["train_objects"])
    assert "no validation split" not in logs[2]
    too_many = TrainConfig(data="procedural", procedural={"n_objects": 12, "poses": 12, "size": 32}, val_objects=99)
    with pytest.raises(CirclatError, match="val_objects 99"):
        train(too_many, progress=False, log=lambda *a: None)
