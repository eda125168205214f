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

"""The robustness bench (:mod:`ros2_circlat.bench.robustness`): its scoring (AUROC, confidence
summaries, coverage) against known values, its families and levels, and the CLI's tables, plots and
JSON."""

import math

import cv2
import numpy as np
import pytest

from ros2_circlat.data.perturb import Perturbation
from ros2_circlat.data.textures import TEST_TEXTURES
from ros2_circlat.errors import CirclatError
from ros2_circlat.metrics import auroc, confidence_summary, coverage_errors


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
        "tiny + crop:=mask (true mask) + peer check",
        "tiny + crop:=mask (mask +-4 px)",
        "tiny + crop:=mask (mask +-4 px) + peer check",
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
    # as the node publishes with peer_check: the vote of the model, polar correlation on the crops and on
    # the silhouettes, and the confidence reweighed (rated like the model's)
    assert "confidence" in rows[-1]["methods"]["tiny + crop:=mask (mask +-4 px) + peer check"]
    for f in ("robustness.md", "sensitivity_coil20.png", "confidence_roc.png"):
        assert (out / f).is_file()
    md = (out / "robustness.md").read_text()
    assert "| robot | robot |" in md and "tiny sub-bin" in md and "AUROC confidence, grasp" in md
    assert set(rows[-1]["methods"]["tiny"]["confidence"]) >= {"auroc_within_10", "auroc_grasp_within_10"}
    assert main(["bench", "robustness", "--coil", str(coil), "--model", "bad", "--out", str(out)]) == 2
    assert "LABEL=CHECKPOINT" in capsys.readouterr().err


def test_the_peer_check_rows_are_what_the_node_publishes(tiny_checkpoint, procedural_set, tmp_path):
    """LatentMethod(peer_check=True): the model's sub-bin estimate on each mask crop, then the node's
    peer_check on the same colour crops and the silhouettes of the same masks, built here with the
    imaging functions the node's inputs call."""
    from ros2_circlat.bench.robustness import LatentMethod, PairSet
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.classical import PeerView, peer_check
    from ros2_circlat.imaging import crop_mask, crop_silhouette

    rng = np.random.default_rng(3)
    ref, cur, rm, cm, alpha = [], [], [], [], []
    for k in range(6):
        a, b = rng.integers(0, 36, 2)
        for imgs, masks, pose in ((ref, rm, a), (cur, cm, b)):
            img = np.zeros((96, 96, 3), np.uint8)
            x, y = (int(v) for v in rng.integers(10, 54, 2))
            img[y : y + 32, x : x + 32] = procedural_set.images[k, pose]
            imgs.append(img)
            masks.append(img.max(2) > 0)
        alpha.append(float((b - a) * 2 * math.pi / 36))  # any truth: the test compares estimates
    pairs = PairSet(np.stack(ref), np.stack(cur), np.array(alpha), np.stack(rm), np.stack(cm))
    model, _ = load_checkpoint(tiny_checkpoint)
    plain = LatentMethod(model, crop="mask")(pairs)
    voted = LatentMethod(model, crop="mask", peer_check=True)(pairs)
    for i in range(len(alpha)):
        m = [(v[i].astype(np.uint8) * 255) for v in (pairs.ref_mask, pairs.cur_mask)]
        crops = [crop_mask(v[i], mm) for v, mm in zip((pairs.ref, pairs.cur), m)]
        aux = (PeerView(crop_silhouette(m[0])), PeerView(crop_silhouette(m[1])))
        want = peer_check(float(plain["subbin"][i]), "mask", crops[0], crops[1], aux)
        assert voted["subbin"][i] == pytest.approx(want.yaw, abs=1e-9)
        assert voted["confidence"][i] == pytest.approx(plain["confidence"][i] * want.factor, rel=1e-6, abs=1e-12)
    # the same pairs as files through circlat estimate (crop mask from the masks given): the bench's rows
    import csv
    import json
    import subprocess
    import sys

    from ros2_circlat.angles import rep103_to_image, wrap_pi

    rows = []
    for i in range(len(alpha)):
        row = {}
        for side, imgs, masks in (("ref", pairs.ref, pairs.ref_mask), ("cur", pairs.cur, pairs.cur_mask)):
            cv2.imwrite(str(tmp_path / f"{i}{side}.png"), cv2.cvtColor(imgs[i], cv2.COLOR_RGB2BGR))
            cv2.imwrite(str(tmp_path / f"{i}{side}_m.png"), masks[i].astype(np.uint8) * 255)
            row[side], row[f"{side}_mask"] = f"{i}{side}.png", f"{i}{side}_m.png"
        rows.append(row)
    with open(tmp_path / "pairs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    run = subprocess.run(
        [sys.executable, "-m", "ros2_circlat.cli", "estimate", "--pairs", str(tmp_path / "pairs.csv"), "--set",
         f"model_path={tiny_checkpoint}", "--set", "confidence_threshold=-1", "--json", "-"],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)
    yaw = np.array([float(rep103_to_image(r["yaw"])) for r in got])
    np.testing.assert_allclose(np.asarray(wrap_pi(yaw - voted["subbin"])), 0.0, atol=1e-4)
    np.testing.assert_allclose([r["confidence"] for r in got], voted["confidence"], rtol=1e-4, atol=1e-6)


def test_confidence_summary_gives_risk_and_coverage_at_the_threshold():
    """Known values: four pairs, three at or over the threshold, one of those 20 degrees off (a wrong
    grasp); a half turn off is a right grasp."""
    yaw = np.radians([0.0, 180.0, 20.0, 0.0])
    got = confidence_summary(np.zeros(4), yaw, np.array([0.99, 0.98, 0.99, 0.5]), np.ones(4), threshold=0.97)
    assert got["answered"] == 0.75 and got["right_answered"] == pytest.approx(2 / 3) and got["threshold"] == 0.97
    # ECE over the bins: [0.5] one right pair at 0.5 -> 0.5; [0.9, 1) three at 0.9867 mean, 2 right -> 0.32
    assert got["ece_grasp"] == pytest.approx((0.5 + 3 * abs(2 / 3 - (0.99 + 0.98 + 0.99) / 3)) / 4)
