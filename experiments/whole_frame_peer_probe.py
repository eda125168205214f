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


"""Probe: the peer check on the whole frame (crop:=none), on the mask head's own masks. Each view's
head mask (largest piece of p > 0.5, ``--rotations`` quarter turns) cuts the colour crop and the
silhouette; polar correlation on them reweighs the confidence (the factor alone) or also votes on
the angle (the crop:=mask rule). Rendered scenes (``--scenes``) or COIL-20 objects 1-10 at the
robot level (``--coil``, the bench's pairs and test backgrounds).

python3 experiments/whole_frame_peer_probe.py CKPT --scenes SCENES
python3 experiments/whole_frame_peer_probe.py CKPT --coil COIL20_DIR --seed 1000 [--rotations 4]"""

import argparse

import numpy as np
from scipy import ndimage

from ros2_circlat.angles import wrap_pi
from ros2_circlat.bench.robustness import coil_pairs, level_bank
from ros2_circlat.classical import PeerView, peer_check
from ros2_circlat.data.perturb import sweep_families
from ros2_circlat.data.scenes import load_scenes, read_view
from ros2_circlat.data.textures import coil_sources, texture_bank
from ros2_circlat.estimator import Estimator
from ros2_circlat.imaging import crop_mask, crop_silhouette
from ros2_circlat.metrics import auroc, e_2pi, e_pi


def head_mask(est: Estimator, img: np.ndarray, rotations: int) -> np.ndarray | None:
    p = est.object_probability(img, rotations)
    lab, n = ndimage.label(p > 0.5)
    if n == 0:
        return None
    mass = ndimage.sum(p, lab, range(1, n + 1))
    return ((lab == 1 + int(np.argmax(mass))) * 255).astype(np.uint8)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint")
    ap.add_argument("--scenes")
    ap.add_argument("--coil")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--pairs", type=int, default=200)
    ap.add_argument("--rotations", type=int, default=1)
    a = ap.parse_args()
    est = Estimator(a.checkpoint)
    if a.scenes:
        ref, cur, truth = [], [], []
        for s in load_scenes(a.scenes)["scenes"]:
            v = {k: read_view(a.scenes, s["scene"], k) for k in "ab"}
            if all((v[k][2] == 1).any() for k in "ab"):
                ref.append(v["a"][0])
                cur.append(v["b"][0])
                truth.append(float(s["yaw"]))
        t = np.asarray(truth)
    else:
        p = sweep_families()["robot"][0][1]
        pairs = coil_pairs(
            coil_sources(a.coil, objects=list(range(1, 11))), p, a.pairs, a.seed, level_bank(texture_bank("test"), p)
        )
        ref, cur, t = list(pairs.ref), list(pairs.cur), pairs.alpha
    r = est.estimate(ref, cur)
    y0, c0 = np.asarray(r.yaw, float), np.asarray(r.confidence, float)
    y1, c1 = y0.copy(), c0.copy()
    for i, (ra, rb) in enumerate(zip(ref, cur)):
        ma, mb = head_mask(est, ra, a.rotations), head_mask(est, rb, a.rotations)
        if ma is None or mb is None:
            c1[i] = 0.0
            continue
        aux = (PeerView(crop_silhouette(ma)), PeerView(crop_silhouette(mb)))
        pc = peer_check(float(y0[i]), "mask", crop_mask(ra, ma), crop_mask(rb, mb), aux)
        y1[i], c1[i] = pc.yaw, c0[i] * pc.factor
    for name, y, c in (("whole frame", y0, c0), ("factor only", y0, c1), ("factor and vote", y1, c1)):
        ok = np.degrees(np.abs(wrap_pi(2 * (y - t)) / 2)) <= 10
        print(f"{name:16s} E_pi {e_pi(t, y).mean():.4f} E_2pi {e_2pi(t, y).mean():.4f} AUROC {auroc(c, ok):.3f}")


if __name__ == "__main__":
    main()
