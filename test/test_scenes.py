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

"""`circlat data scenes` (pybullet RGB-D pairs) against geometry built without the generator, and
`circlat bench scenes` on them."""

import json
import math

import cv2
import numpy as np
import pytest
import torch

pytest.importorskip("pybullet")

from ros2_circlat.angles import wrap_pi  # noqa: E402
from ros2_circlat.classical import polar_phase_correlation  # noqa: E402
from ros2_circlat.cli import main  # noqa: E402
from ros2_circlat.data.scenes import load_scenes, read_view, render_scenes  # noqa: E402
from ros2_circlat.depth import segment_depth  # noqa: E402
from ros2_circlat.errors import CirclatError  # noqa: E402
from ros2_circlat.imaging import crop_mask  # noqa: E402


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    dst = tmp_path_factory.mktemp("scenes") / "s"
    render_scenes(dst, 16, 128, 128, seed=3, workers=2, progress=False)
    return dst


def test_depth_is_the_distance_along_the_axis_to_the_table(scenes):
    """Table pixels, fitted by least squares (not the segmenter's RANSAC): the table is the plane z = 0
    under the camera, so along the optical axis it lies camera_height / cos(tilt) away."""
    meta = load_scenes(scenes)
    checked = 0
    for s in meta["scenes"]:
        if s["bin"]:
            continue  # bin walls are instance 0 too
        _, depth, inst = read_view(scenes, s["scene"], "a")
        ys, xs = np.nonzero((inst == 0) & np.isfinite(depth))
        A = np.stack([xs, ys, np.ones_like(xs)], 1).astype(np.float64)
        plane, *_ = np.linalg.lstsq(A, 1.0 / depth[ys, xs], rcond=None)
        centre = 1.0 / (plane @ [63.5, 63.5, 1.0])
        want = s["views"]["a"]["camera_height_m"] / math.cos(math.radians(s["tilt_deg"]))
        assert abs(centre - want) < 0.005 * want  # measured within 0.1 %
        checked += 1
    assert checked >= 5


def test_the_depth_segmenter_finds_pybullets_own_instance(scenes):
    ious = []
    for s in load_scenes(scenes)["scenes"]:
        for v in "ab":
            _, depth, inst = read_view(scenes, s["scene"], v)
            on, truth = segment_depth(depth).mask > 0, inst == 1
            assert truth.sum() == s["views"][v]["target_px"] > 20
            ious.append((on & truth).sum() / (on | truth).sum())
    assert np.median(ious) > 0.9  # measured 0.99 on 400 scenes


def test_the_object_position_from_depth_is_that_of_pybullets_own_instance(scenes):
    """The pose's position (crop:=depth with camera_info): the depth segmenter's object back-projected by
    the renderer's intrinsics lies within 1 cm of the same for pybullet's own instance mask (the visible
    surface's centre, in the optical frame), about the camera's height away. Measured on these 32 views:
    median 0.15 mm, 30 within 1 cm, the worst 12 mm."""
    from ros2_circlat.depth import object_position

    meta = load_scenes(scenes)
    off = []
    for s in meta["scenes"]:
        for v in "ab":
            _, depth, inst = read_view(scenes, s["scene"], v)
            got = object_position(depth, segment_depth(depth).mask, s["intrinsics"])
            want = object_position(depth, (inst == 1).astype(np.uint8), s["intrinsics"])
            off.append(float(np.linalg.norm(np.subtract(got, want))))
            assert 0.5 * s["views"][v]["camera_height_m"] < want[2] < 1.1 * s["views"][v]["camera_height_m"]
    assert np.median(off) < 0.0005 and np.mean(np.array(off) < 0.01) > 0.8, off


def test_the_truth_turn_is_what_the_images_show(scenes):
    """Polar correlation of the instance-mask crops (the renderer's masks) reads the recorded turn:
    its sign and size, with the half turn folded (some objects look alike turned by 180 degrees)."""
    err = []
    for s in load_scenes(scenes)["scenes"]:
        crops = []
        for v in "ab":
            rgb, _, inst = read_view(scenes, s["scene"], v)
            crops.append(cv2.resize(crop_mask(rgb, np.where(inst == 1, 255, 0).astype(np.uint8)), (64, 64)))
        d = abs(float(wrap_pi(polar_phase_correlation(*crops) - s["yaw"])))
        err.append(math.degrees(min(d, math.pi - d)))
    assert np.median(err) < 3.0  # measured 0.9 degrees (400 scenes: 0.93)


def test_the_camera_frames_the_whole_target(scenes):
    """Each view shows the whole target (no pixel of it on the frame's edge) at a size a camera
    pointed at it would see: its extent a share of the frame's height (measured over 400 scenes:
    median 0.30, 1st percentile 0.11)."""
    extents = []
    for s in load_scenes(scenes)["scenes"]:
        for v in "ab":
            target = read_view(scenes, s["scene"], v)[2] == 1
            if not target.any():
                continue
            assert not (target[0].any() or target[-1].any() or target[:, 0].any() or target[:, -1].any()), s["scene"]
            ys, xs = np.nonzero(target)
            extents.append(max(np.ptp(xs), np.ptp(ys)) / target.shape[0])
    assert len(extents) >= 28
    assert 0.2 < np.median(extents) < 0.5


def test_scene_views_train_the_mask_head_on_the_frame_and_the_targets_mask(scenes):
    """SceneViews (the ``rendered_scenes`` training source): unturned and unperturbed, a view is the
    frame and the target's instance mask area-averaged to the model size (cv2, not the sampler's
    torch path); turned, offset, scaled and relit, the mask keeps the target's area within the
    scale's range."""
    from ros2_circlat.data.perturb import TRAIN, Perturbation
    from ros2_circlat.data.scenes import SceneViews

    plain = SceneViews(scenes, 32, 3, Perturbation(), seed=0, turn=False, progress=False)
    assert len(plain) == 32
    x, m = plain.views(4, torch.tensor([0, 1, 6, 7]))
    for k, (scene, v) in enumerate((("00000", "a"), ("00000", "b"), ("00003", "a"), ("00003", "b"))):
        rgb, _, inst = read_view(scenes, scene, v)
        want = cv2.resize(rgb, (32, 32), interpolation=cv2.INTER_AREA) / 255.0
        want_m = cv2.resize(np.where(inst == 1, 1.0, 0.0), (32, 32), interpolation=cv2.INTER_AREA)
        assert np.abs(x[k].permute(1, 2, 0).numpy() - want).max() < 3 / 255
        assert np.abs(m[k, 0].numpy() - want_m).max() < 3 / 255
    turned = SceneViews(scenes, 32, 3, TRAIN, seed=1, progress=False)
    j = torch.arange(len(turned))
    xt, mt = turned.views(len(j), j)
    _, mp = plain.views(len(j), j)
    area, area0 = mt.sum((1, 2, 3)), mp.sum((1, 2, 3))
    seen = area0 > 4
    ratio = (area[seen] / area0[seen]).numpy()
    assert 0.5 < np.median(ratio) < 1.5 and seen.sum() >= 28  # scale 1 +- 0.125: area 0.77-1.27
    a, b, r, (ma, mb), _ = turned.sample(6)
    assert a.shape == b.shape == (6, 3, 32, 32) and ma.shape == (6, 1, 32, 32) and not r.any()


def test_scenes_are_deterministic_and_refuse_bad_arguments(scenes, tmp_path):
    again = render_scenes(tmp_path / "again", 2, 128, 128, seed=3, workers=1, progress=False)
    for name in ("a_rgb.png", "b_depth.png", "b_instances.png"):
        assert np.array_equal(
            cv2.imread(str(again / "00001" / name), cv2.IMREAD_UNCHANGED),
            cv2.imread(str(scenes / "00001" / name), cv2.IMREAD_UNCHANGED),
        )
    with pytest.raises(CirclatError, match="families"):
        render_scenes(tmp_path / "x", 2, families=("marble",), progress=False)
    with pytest.raises(CirclatError, match="scenes.yaml"):
        load_scenes(tmp_path)


def test_bench_scenes_scores_every_method_on_every_input(scenes, tiny_checkpoint, tmp_path, capsys):
    out = tmp_path / "bench"
    main(
        [
            "bench",
            "scenes",
            str(scenes),
            "--checkpoint",
            str(tiny_checkpoint),
            "--out",
            str(out),
            "--quiet",
            "--limit",
            "12",
        ]
    )
    res = json.loads((out / "scenes.json").read_text())
    assert res["pairs"] == 12 and res["depth_mask_iou_median"] > 0.9
    for crop in ("none", "depth", "mask", "grabcut"):
        for m in ("model, one pass", "polar correlation", "Fourier-Mellin"):
            r = res["rows"][f"{m} | {crop}"]
            assert r["n"] == 12 and 0 <= r["E_pi"] <= 1
    assert "auroc_grasp_within_10" in res["rows"]["model, one pass + peer check | grabcut"]
    assert res["grabcut_ms_median"] > 0 and 0 <= res["grabcut_failures"] <= 24
    assert res["grabcut_seed"] == "circlat_tabletop.pt"  # the node's default: that model's head seeds GrabCut
    # on the true masks' crops polar correlation reads the turn (the test above); on the whole frame it cannot
    assert res["rows"]["polar correlation | mask"]["median_deg"] < 3.0
    assert res["rows"]["polar correlation | none"]["median_deg"] > 10.0
    assert "model, accurate | none" not in res["rows"]  # the tiny model is not object-centred: one pass only
    assert "| polar correlation on height | crop:=depth |" in capsys.readouterr().out
    assert (out / "examples.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_object_splits_are_disjoint_and_cover_the_catalogue():
    from ros2_circlat.data.scenes import split_catalogue
    from ros2_circlat.data.synth import mesh_catalogue

    cat = mesh_catalogue()
    parts = {s: set(split_catalogue(cat, s)) for s in ("train", "val", "test")}
    assert parts["train"] | parts["val"] | parts["test"] == set(cat)
    assert not (parts["train"] & parts["val"] or parts["train"] & parts["test"] or parts["val"] & parts["test"])
    assert "random_urdfs/004/004.urdf" in parts["test"] and "random_urdfs/013/013.urdf" in parts["val"]
    assert 150 <= len(parts["test"]) <= 250  # a fifth of the thousand meshes
    with pytest.raises(CirclatError, match="split"):
        split_catalogue(cat, "holdout")


def test_a_scene_bag_carries_depth_that_bag_evaluate_crops_by(scenes, tiny_checkpoint, tmp_path):
    from ros2_circlat.bag.evaluate import evaluate_bag
    from ros2_circlat.bag.read import iter_triples
    from ros2_circlat.bag.write import make_scene_bag
    from ros2_circlat.depth import mask_from_depth
    from ros2_circlat.estimator import Estimator
    from ros2_circlat.resources import shipped_file

    bag = make_scene_bag(scenes, tmp_path / "rgbd", pairs=5, compress="zstd", progress=False)
    triples = list(iter_triples(bag, depth=True))
    assert len(triples) == 5
    for t, s in zip(triples, load_scenes(scenes)["scenes"]):
        rgb, depth, _ = read_view(scenes, s["scene"], "a")
        assert np.array_equal(t.reference, rgb)
        same = np.isfinite(depth)
        assert np.array_equal(np.isfinite(t.reference_depth), same)
        assert np.abs(t.reference_depth[same] - depth[same]).max() < 1e-6  # whole millimetres both ways
        assert abs(float(wrap_pi(t.yaw - s["yaw"]))) < 1e-9  # REP 103 in the bag, the image sign back out
    got = evaluate_bag(bag, tiny_checkpoint, crop="depth", peer_check=False)
    est = Estimator(tiny_checkpoint)
    crops = [
        [crop_mask(v, mask_from_depth(d)) for v, d in ((t.reference, t.reference_depth), (t.current, t.current_depth))]
        for t in triples
    ]
    want = est.estimate([c[0] for c in crops], [c[1] for c in crops]).yaw
    from ros2_circlat.classical import PeerView, peer_check
    from ros2_circlat.depth import object_from_depth
    from ros2_circlat.metrics import angle_error_summary

    truth = np.array([t.yaw for t in triples])
    assert got["n"] == 5 and got["pairs_without_object"] == 0 and not got["peer_check"]
    assert abs(got["E_pi"] - angle_error_summary(truth, want)["E_pi"]) < 1e-9
    # with the node's peer check (the default): the depth peers' vote on the same crops and height maps
    heights = []
    for t in triples:
        pair = [object_from_depth(d) for d in (t.reference_depth, t.current_depth)]
        heights.append(tuple(crop_mask(h, m) for m, h in pair))
    voted = [
        peer_check(float(y), "depth", c[0], c[1], (PeerView(h[0]), PeerView(h[1]))).yaw
        for y, c, h in zip(want, crops, heights)
    ]
    got = evaluate_bag(bag, tiny_checkpoint, crop="depth")
    assert got["peer_check"] and abs(got["E_pi"] - angle_error_summary(truth, np.array(voted))["E_pi"]) < 1e-9
    got = evaluate_bag(bag, tiny_checkpoint, crop="grabcut")  # colour alone: each view cut in its centre
    assert got["n"] + got["pairs_without_object"] == 5 and got["crop"] == "grabcut"
    with pytest.raises(CirclatError, match="no depth topic"):
        next(iter_triples(shipped_file("bags", "synth_n5_pairs"), depth=True))


MEASURED_TABLETOP_IOU = (0.72, 0.73)  # two sets of 24 such scenes; the default's head 0.59, 0.64


def test_the_shipped_tabletop_model_finds_unseen_targets_on_an_unseen_table_family(tmp_path):
    """models/circlat_tabletop.pt (the default's mask head trained on rendered scenes of the training
    meshes on three texture families): on scenes of the test meshes on the fourth family (pybullet's own
    textures), its head's mask overlaps the renderer's target mask more than the default's does."""
    from test_train_stages import head_iou_on_scenes

    from ros2_circlat.resources import default_model_path, shipped_file

    scenes = render_scenes(tmp_path / "s", 24, 160, 160, seed=21, families=("pybullet",), split="test", progress=False)
    tabletop, chance = head_iou_on_scenes(shipped_file("models", "circlat_tabletop.pt"), scenes)
    default, _ = head_iou_on_scenes(default_model_path(), scenes)
    assert tabletop > min(MEASURED_TABLETOP_IOU) - 0.15 and tabletop > 10 * chance, (tabletop, chance)
    assert tabletop > default + 0.03, (tabletop, default)  # measured +0.09 and +0.12
    # crop:=grabcut without an ROI: GrabCut seeded by that head draws the target's edge at the frame's
    # resolution (mean IoU at 160 px measured 0.966 and 0.964, the head's own 0.74 and 0.76)
    from ros2_circlat.estimator import Estimator
    from ros2_circlat.grabcut import find_object

    est = Estimator(shipped_file("models", "circlat_tabletop.pt"))
    head, cut = [], []
    for s in load_scenes(scenes)["scenes"]:
        for v in "ab":
            rgb, _, inst = read_view(scenes, s["scene"], v)
            truth, on = inst == 1, est.object_probability(rgb) > 0.5
            try:
                m = find_object(rgb, probability=est.object_probability) > 0
            except CirclatError:
                m = np.zeros_like(truth)
            head.append((on & truth).sum() / max(1, (on | truth).sum()))
            cut.append((m & truth).sum() / max(1, (m | truth).sum()))
    assert np.mean(cut) > 0.9 and np.mean(cut) > np.mean(head) + 0.1, (np.mean(cut), np.mean(head))


def test_bench_scenes_and_bag_evaluate_report_what_circlat_estimate_answers(scenes, tiny_checkpoint, tmp_path):
    """The same rendered pairs (crop:=depth, one pass, as published: the peer check) through
    ``bench scenes``, ``bag evaluate`` (a bag of them) and ``circlat estimate`` (their files): the bench's
    per-pair estimates and confidences are the CLI's records, and the bag's E_pi is that of the CLI's."""
    import csv
    import subprocess
    import sys

    from ros2_circlat.angles import rep103_to_image
    from ros2_circlat.bag.evaluate import evaluate_bag
    from ros2_circlat.bag.write import make_scene_bag
    from ros2_circlat.bench.scenes import run_scenes
    from ros2_circlat.metrics import angle_error_summary

    res = run_scenes(scenes, str(tiny_checkpoint), accurate=False, limit=6, progress=False)
    skipped = {s["scene"] for s in res["skipped"]}
    listed = [s for s in load_scenes(scenes)["scenes"][:6] if s["scene"] not in skipped]
    csv_path = tmp_path / "pairs.csv"
    with open(csv_path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["ref", "cur", "ref_depth", "cur_depth"])
        for s in listed:
            d = scenes / s["scene"]
            w.writerow([d / "a_rgb.png", d / "b_rgb.png", d / "a_depth.png", d / "b_depth.png"])
    run = subprocess.run(
        [sys.executable, "-m", "ros2_circlat.cli", "estimate", "--pairs", str(csv_path), "--set",
         f"model_path={tiny_checkpoint}", "--set", "confidence_threshold=-1", "--set", "accuracy=fast", "--json", "-"],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)
    assert len(got) == res["pairs"] == len(listed) >= 4 and {r["crop"] for r in got} == {"depth"}
    bench = res["per_pair"]["estimates"]["model, one pass + peer check | depth"]
    bench_conf = res["per_pair"]["confidence"]["model, one pass + peer check | depth"]
    mine = [float(rep103_to_image(r["yaw"])) for r in got]
    np.testing.assert_allclose(np.asarray(wrap_pi(np.array(mine) - bench)), 0.0, atol=1e-4)
    np.testing.assert_allclose([r["confidence"] for r in got], bench_conf, rtol=1e-4, atol=1e-6)

    bag = make_scene_bag(scenes, tmp_path / "rgbd", pairs=5, compress="zstd", progress=False)
    from_bag = evaluate_bag(bag, tiny_checkpoint, crop="depth")
    first = [i for i, s in enumerate(listed) if s in load_scenes(scenes)["scenes"][:5]]
    if len(first) == 5 and from_bag["n"] == 5:
        truth = [listed[i]["yaw"] for i in first]
        assert from_bag["E_pi"] == pytest.approx(angle_error_summary(truth, [mine[i] for i in first])["E_pi"], abs=1e-6)
    else:  # a scene without a depth segmentation: the bag skips it as the bench does
        assert from_bag["n"] + from_bag["pairs_without_object"] == 5
