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

import shutil

import cv2
import numpy as np
import pytest
import yaml
from conftest import COIL20, needs_coil20

from ros2_circlat.cli import main
from ros2_circlat.data.apc import build_apc_proc, mask_path, read_mask, square_crop_box, write_apc_proc
from ros2_circlat.data.coil import build_coil_proc, detect_naming, scan_coil
from ros2_circlat.data.poseset import PairSampler, PoseSet, degenerate_objects, load_poseset, make_folds
from ros2_circlat.data.procedural import make_procedural, random_shape
from ros2_circlat.errors import CirclatError
from ros2_circlat.imaging import rotate_about_centre


def write_coil_like(d, naming="angle", objects=(3, 7, 11, 12), size=48):
    d.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for o in objects:
        base = cv2.cvtColor(random_shape(size, rng), cv2.COLOR_RGB2BGR)
        for i in range(72):
            key = i * 5 if naming == "angle" else i
            cv2.imwrite(str(d / f"obj{o}__{key}.png"), np.roll(base, i, axis=1))
    return d


@pytest.mark.parametrize("naming", ["angle", "index"])
def test_coil_proc_layout_and_rotation(tmp_path, naming):
    src = write_coil_like(tmp_path / "coil", naming)
    assert detect_naming(scan_coil(src)) == naming
    canon = tmp_path / "canon.yaml"
    canon.write_text("obj3: 10\nobj7: 0\nobj11: 355\nobj12: 40\n")
    ps = build_coil_proc(src, canonical=str(canon), size=64, progress=False)
    assert ps.images.shape == (4, 72, 64, 64, 3) and ps.objects == ["obj3", "obj7", "obj11", "obj12"]
    assert len(ps.folds) == 4 and sorted(sum(ps.folds, [])) == sorted(ps.objects)
    for k in (1, 9, 18, 40):  # pose k is the canonical pose rotated by 5k degrees
        expect = rotate_about_centre(ps.images[0, 0], 5 * k).astype(float)
        got = ps.images[0, k].astype(float)
        inside = cv2.circle(np.zeros((64, 64), np.uint8), (32, 32), 26, 1, -1).astype(bool)
        assert np.abs(got - expect)[inside].mean() < 12
        other = rotate_about_centre(ps.images[0, 0], 5 * k + 20).astype(float)
        assert np.abs(got - other)[inside].mean() > np.abs(got - expect)[inside].mean()
    dst = tmp_path / "out"
    assert main(["data", "coil-proc", str(src), str(dst), "--canonical", str(canon), "--size", "32"]) == 0
    back = load_poseset(dst)
    assert back.images.shape == (4, 72, 32, 32, 3)
    assert len(list((dst / "images" / "obj3").glob("*.png"))) == 72


def test_coil_proc_errors(tmp_path, capsys):
    assert main(["data", "coil-proc", str(tmp_path / "nope"), str(tmp_path / "o")]) == 2
    assert "nope" in capsys.readouterr().err
    src = write_coil_like(tmp_path / "c", "angle", objects=(5,))
    # the default COIL-100 map asks for 24 objects this folder lacks
    with pytest.raises(CirclatError, match="have no images"):
        build_coil_proc(src, progress=False)


@pytest.fixture(scope="module")
def tiny_scan(tmp_path_factory):
    pytest.importorskip("pybullet")
    from ros2_circlat.data.synth import render_scans

    d = tmp_path_factory.mktemp("scan") / "scan"
    render_scans(d, n_objects=3, cameras="1,5", poses=12, width=160, height=128, seed=3, workers=1, progress=False)
    return d


def test_synth_scan_layout_and_masks(tiny_scan):
    objs = sorted(p.name for p in tiny_scan.iterdir() if p.is_dir())
    assert objs == ["synth_000", "synth_001", "synth_002"]
    for o in objs:
        for cam in (1, 5):
            for a in range(0, 360, 30):
                im = cv2.imread(str(tiny_scan / o / f"N{cam}_{a}.jpg"))
                assert im is not None and im.shape == (128, 160, 3)
                m = read_mask(mask_path(tiny_scan, o, cam, a))
                assert 20 < m.sum() < m.size * 0.6  # the object is there and is not the background
    assert (tiny_scan / "synth.yaml").is_file()


def test_synth_is_deterministic(tiny_scan, tmp_path):
    from ros2_circlat.data.synth import render_scans

    again = render_scans(
        tmp_path / "again", n_objects=3, cameras="5", poses=12, width=160, height=128, seed=3, workers=1, progress=False
    )
    a = cv2.imread(str(tiny_scan / "synth_001" / "N5_60.jpg"))
    b = cv2.imread(str(again / "synth_001" / "N5_60.jpg"))
    assert np.array_equal(a, b)


def test_bodies_of_revolution_look_the_same_at_every_pose_and_other_objects_do_not(tmp_path):
    """``--revolution``: upright, centred lathe meshes (cylinder, frustum, vase, bottle, bowl, ball);
    the turntable's turn is invisible in their renders (the same pixels at every pose), while a
    catalogue object's views differ; both are drawn (a mask of a plausible size)."""
    pytest.importorskip("pybullet")
    from ros2_circlat.data.synth import PROFILES, render_scans

    d = render_scans(
        tmp_path / "rev", n_objects=1, revolution=6, cameras="3", poses=4, width=160, height=128, seed=4,
        workers=1, progress=False,
    )  # fmt: skip
    spec = yaml.safe_load((d / "synth.yaml").read_text())
    assert [o["name"] for o in spec["objects"]] == ["synth_000"] + [f"rev_{i:03d}" for i in range(6)]
    assert [o["urdf"].split(":")[1] for o in spec["objects"][1:]] == list(PROFILES)
    for o in ["synth_000"] + [f"rev_{i:03d}" for i in range(6)]:
        views = [cv2.imread(str(d / o / f"N3_{a}.jpg")).astype(np.int16) for a in (0, 90, 180, 270)]
        m = read_mask(mask_path(d, o, 3, 0))
        assert 30 < m.sum() < m.size * 0.5, o
        change = max(int(np.abs(v - views[0]).max()) for v in views[1:])
        if o.startswith("rev_"):
            assert change == 0, o  # measured: 0 grey levels for each of the six profiles
        else:
            assert change > 50, o


def test_labelled_bodies_of_revolution_keep_their_silhouette_and_show_the_label_turning(tmp_path):
    """``--labelled``: lathe meshes with a label on one side: the silhouette is the same at every pose
    (the mask identical), the pixels are not (the label turns with the body); the label texture itself
    is plain white outside one band."""
    pytest.importorskip("pybullet")
    from ros2_circlat.data.synth import label_texture, render_scans

    tex = label_texture(3)
    assert tex.shape == (256, 256, 3) and (tex == 255).all(-1).mean() > 0.75 and (tex < 255).any()
    d = render_scans(
        tmp_path / "lab", n_objects=0, labelled=4, cameras="2", poses=4, width=160, height=128, seed=4,
        workers=1, progress=False,
    )  # fmt: skip
    spec = yaml.safe_load((d / "synth.yaml").read_text())
    assert [o["name"] for o in spec["objects"]] == [f"lab_{i:03d}" for i in range(4)]
    for o in spec["objects"]:
        name = o["name"]
        masks = [read_mask(mask_path(d, name, 2, a)) for a in (0, 90, 180, 270)]
        assert all(np.array_equal(m, masks[0]) for m in masks[1:]), name
        views = [cv2.imread(str(d / name / f"N2_{a}.jpg")).astype(np.int16) for a in (0, 90, 180, 270)]
        inside = masks[0]
        change = max(float(np.abs(v - views[0])[inside].max()) for v in views[1:])
        assert change > 40, name  # the label in view at some poses, not at others; measured 82-180


def test_synth_scans_refuses_nothing_to_render(tmp_path):
    pytest.importorskip("pybullet")
    from ros2_circlat.data.synth import render_scans

    with pytest.raises(CirclatError, match="--objects 0 --revolution 0"):
        render_scans(tmp_path / "none", n_objects=0, revolution=0, cameras="3", poses=4, progress=False)
    assert not (tmp_path / "none").exists()


def test_apc_proc_crop_keeps_every_masked_pixel(tiny_scan, tmp_path):
    sets = build_apc_proc(tiny_scan, "N1,N5", size=64, poses=12, n_test=1, progress=False)
    assert set(sets) == {1, 5}
    for cam, ps in sets.items():
        assert ps.images.shape == (3, 12, 64, 64, 3) and len(ps.folds[0]) == 1
        for o in ps.objects:
            masks = [read_mask(mask_path(tiny_scan, o, cam, a)) for a in range(0, 360, 30)]
            x0, y0, side = square_crop_box(masks, 0.05)
            for m in masks:
                ys, xs = np.nonzero(m)
                assert xs.min() >= x0 and xs.max() < x0 + side and ys.min() >= y0 and ys.max() < y0 + side
        # erased background: image corners are the background colour
        assert ps.images[:, :, :3, :3].max() == 0
    out = write_apc_proc(sets, tmp_path / "apc")
    assert load_poseset(out / "N5").images.shape == (3, 12, 64, 64, 3)


def test_apc_proc_bad_inputs(tiny_scan, tmp_path, capsys):
    bad = tmp_path / "bad"
    shutil.copytree(tiny_scan, bad)
    mask_path(bad, "synth_001", 5, 30).unlink()
    with pytest.raises(CirclatError, match=r"N5_30_mask\.pbm"):
        build_apc_proc(bad, "N5", poses=12, progress=False)
    report = {}
    sets = build_apc_proc(bad, "N5", poses=12, skip_missing=True, report=report, n_test=1, progress=False)
    assert sets[5].objects == ["synth_000", "synth_002"] and len(report["skipped"]) == 1
    shutil.copy(mask_path(tiny_scan, "synth_001", 5, 30), mask_path(bad, "synth_001", 5, 30))
    (bad / "synth_002" / "N5_60.jpg").write_bytes(b"garbage")
    with pytest.raises(CirclatError, match=r"N5_60\.jpg"):
        build_apc_proc(bad, "N5", poses=12, progress=False, skip_missing=False)
    rc = main(["data", "apc-proc", str(bad), str(tmp_path / "out"), "--camera", "N5"])
    assert rc == 2 and not (tmp_path / "out").exists()  # nothing half-written left behind
    assert not list(tmp_path.glob(".out*"))
    assert "N5_" in capsys.readouterr().err


def test_apc_proc_mask_of_another_size_is_one_line(tiny_scan, tmp_path, capsys):
    """A mask of another size than its scan's other masks and images: one line naming it (it was a
    numpy ValueError traceback from the union of the masks)."""
    bad = tmp_path / "bad"
    shutil.copytree(tiny_scan, bad)
    m = mask_path(bad, "synth_001", 5, 90)
    cv2.imwrite(str(m), cv2.resize(cv2.imread(str(m), cv2.IMREAD_GRAYSCALE), (80, 64), interpolation=cv2.INTER_NEAREST))
    with pytest.raises(CirclatError, match=r"N5_90_mask\.pbm is 80x64"):
        build_apc_proc(bad, "N5", poses=12, progress=False)
    assert main(["data", "apc-proc", str(bad), str(tmp_path / "out"), "--camera", "N5"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "N5_90_mask.pbm" in err


def test_apc_proc_takes_the_pose_count_from_our_renderer(tiny_scan, tmp_path, capsys):
    # tiny_scan was rendered at 12 poses (30-degree steps): without --poses apc-proc reads that from
    # synth.yaml instead of assuming APC's 120 (whose N1_3.jpg does not exist there)
    assert main(["data", "apc-proc", str(tiny_scan), str(tmp_path / "out"), "--camera", "N1", "--size", "32"]) == 0
    assert load_poseset(tmp_path / "out" / "N1").images.shape == (3, 12, 32, 32, 3)
    assert "N1: 3 objects x 12 poses" in capsys.readouterr().out
    bad = tmp_path / "bad"
    shutil.copytree(tiny_scan, bad)
    (bad / "synth.yaml").write_text((bad / "synth.yaml").read_text().replace("poses: 12", "poses: twelve"))
    assert main(["data", "apc-proc", str(bad), str(tmp_path / "out2"), "--camera", "N1"]) == 2
    assert "poses 'twelve' is not a positive whole number" in capsys.readouterr().err
    assert not (tmp_path / "out2").exists()


def test_folds_and_pairs():
    names = [f"o{i}" for i in range(24)]
    folds = make_folds(names, 4, seed=0)
    assert len(folds) == 4 and all(len(f) == 6 for f in folds) and sorted(sum(folds, [])) == sorted(names)
    assert make_folds(names, 1, seed=1, n_test=7)[0] != make_folds(names, 1, seed=2, n_test=7)[0]
    ps = make_procedural(n_objects=6, poses=24, size=16)
    train, test = ps.split(0)
    assert set(train).isdisjoint(test) and len(train) + len(test) == 6
    smp = PairSampler(ps, train, every_rot=4)
    assert len(smp) == len(train) * 24 * 6
    x, y, r = smp.sample(50)
    assert set(r.tolist()) <= set(range(0, 24, 4))
    o, p, s = smp.all_pairs()
    assert len(o) == len(smp)


@needs_coil20
def test_coil_proc_on_real_coil20(tmp_path):
    ps = build_coil_proc(COIL20, objects=["obj1", "obj2", "obj3", "obj4"], size=64, progress=False)
    assert ps.meta["naming"] == "index" and ps.images.shape == (4, 72, 64, 64, 1)
    assert ps.images[0, 0].max() > 100


def test_degenerate_objects_are_the_empty_and_the_scattered_renders():
    """Hand-drawn 64 px renders: a solid square (kept), a square with one dark pose (vanishes), a spray
    of single pixels (scattered dots) and a small disc (kept: 3 % of the frame, one part)."""
    imgs = np.zeros((4, 3, 64, 64, 3), np.uint8)
    imgs[0, :, 20:40, 20:40] = 200
    imgs[1, :, 20:40, 20:40] = 200
    imgs[1, 1] = 0  # pose 1 of 3: nothing rendered
    imgs[2, :, 4:60:4, 4:60:4] = 255  # 196 isolated pixels: no part holds more than 1/196 of them
    cv2.circle(imgs[3, 0], (32, 32), 6, (90, 90, 90), -1)
    imgs[3, 1:] = imgs[3, 0]
    ps = PoseSet(imgs, ["solid", "vanishes", "dots", "small"], "hand", [["solid"]])
    bad = degenerate_objects(ps, every=1)
    assert sorted(bad) == ["dots", "vanishes"]
    assert bad["vanishes"].startswith("pose 1: foreground 0 px")
    assert "largest connected part 1%" in bad["dots"]


def test_merge_posesets_adds_training_objects_and_never_a_test_objects_mesh(tmp_path):
    """scripts/merge_posesets.py: the base's folds stay; an extra object made from the mesh of a base
    test object is left out (its shape would be trained on); the others join as training objects."""
    import subprocess
    import sys
    from pathlib import Path

    import yaml

    root = Path(__file__).resolve().parents[1]
    rng = np.random.default_rng(0)

    def scan(d, meshes):
        d.mkdir()
        objs = [{"name": n, "urdf": u} for n, u in meshes.items()]
        (d / "synth.yaml").write_text(yaml.safe_dump({"objects": objs}))

    base_imgs = rng.integers(0, 255, (3, 4, 8, 8, 1), dtype=np.uint8)
    PoseSet(base_imgs, ["a", "b", "c"], "base", [["b"]]).save(tmp_path / "base")
    scan(tmp_path / "base_scans", {"a": "m/1.urdf", "b": "m/2.urdf", "c": "m/3.urdf"})
    extra_imgs = rng.integers(0, 255, (3, 4, 8, 8, 1), dtype=np.uint8)
    PoseSet(extra_imgs, ["a", "b", "c"], "extra", [["a"]]).save(tmp_path / "extra")
    scan(tmp_path / "extra_scans", {"a": "m/2.urdf", "b": "m/1.urdf", "c": "m/9.urdf"})  # a: b's mesh
    args = [str(tmp_path / n) for n in ("base", "base_scans", "extra", "extra_scans", "merged")]
    proc = subprocess.run(
        [sys.executable, str(root / "scripts" / "merge_posesets.py"), *args], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    merged = load_poseset(tmp_path / "merged")
    assert merged.objects == ["a", "b", "c", "x_b", "x_c"] and merged.folds == [["b"]]
    assert np.array_equal(merged.images[:3], base_imgs) and np.array_equal(merged.images[3:], extra_imgs[1:])
    assert merged.meta["extra_objects_left_out"] == 1 and "1 of" in proc.stdout
