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

"""crop:=grabcut's settings on validation scenes: GrabCut's margin and the size agreement's power.

    python3 experiments/grabcut_probe.py SCENES_VAL [--pairs 400] [--margins 0.08,0.12,0.16,0.2,0.25]

On `circlat data scenes SCENES_VAL --scenes 400 --seed 1 --split val` (validation only): for each
margin, GrabCut in the frame less that share of its side on each edge (ros2_circlat.grabcut), the
default model's one pass on the two crops, and the AUROC of its confidence for "grasp within 10
degrees" times polar correlation's agreement (the peer check) and (smaller mask / larger) ** power,
with the error of the most confident 90 % and 50 %. Also the peer check on the mask head's own masks
(the whole frame, one pass). docs/experiments.md, "GrabCut".
"""

import argparse

import numpy as np
import torch

from ros2_circlat.angles import wrap_pi
from ros2_circlat.classical import peer_agreement
from ros2_circlat.data.scenes import load_scenes, read_view
from ros2_circlat.errors import CirclatError
from ros2_circlat.estimator import Estimator
from ros2_circlat.grabcut import object_from_box
from ros2_circlat.imaging import crop_mask
from ros2_circlat.metrics import auroc, e_pi
from ros2_circlat.preprocess import fit_image, to_tensor
from ros2_circlat.resources import default_model_path


def report(name, truth, yaw, conf):
    err = np.degrees(np.abs(wrap_pi(yaw - truth)))
    ok = np.minimum(err, 180 - err) <= 10
    ep = e_pi(truth, yaw)[np.argsort(-conf)]
    n = len(ep)
    print(
        f"{name:34s} E_pi {e_pi(truth, yaw).mean():.4f}  AUROC {auroc(conf, ok):.3f}  "
        f"kept 90 % {ep[: int(0.9 * n)].mean():.4f}  50 % {ep[: n // 2].mean():.4f}",
        flush=True,
    )


def head_mask(est, rgb):
    """The mask head's one-pass mask at the image's size (what the whole-frame path uses)."""
    import cv2

    x = to_tensor(np.stack([fit_image(rgb, est.cfg)]))
    with torch.no_grad():
        pf, _, _ = est.model.encoder.inference_placement(est.model.normalise(x))
    return (cv2.resize(pf[0, 0].numpy(), rgb.shape[1::-1]) > 0.5).astype(np.uint8) * 255


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scenes")
    ap.add_argument("--pairs", type=int, default=400)
    ap.add_argument("--margins", default="0.08,0.12,0.16,0.2,0.25")
    a = ap.parse_args()
    est = Estimator(str(default_model_path()))
    scenes = load_scenes(a.scenes)["scenes"][: a.pairs]
    views = [[read_view(a.scenes, s["scene"], v)[0] for v in "ab"] for s in scenes]
    truth = np.array([s["yaw"] for s in scenes])
    yaw, conf, peer = [], [], []
    for ra, rb in views:  # the whole frame, the peer check on the head's masks
        r = est.estimate([ra], [rb])
        ma, mb = head_mask(est, ra), head_mask(est, rb)
        f = peer_agreement(float(r.yaw[0]), [(crop_mask(ra, ma), crop_mask(rb, mb))])[0] if ma.any() and mb.any() else 0
        yaw.append(float(r.yaw[0]))
        conf.append(float(r.confidence[0]))
        peer.append(f)
    report("whole frame", truth, np.array(yaw), np.array(conf))
    report("whole frame, peer on head masks", truth, np.array(yaw), np.array(conf) * np.array(peer))
    for margin in (float(m) for m in a.margins.split(",")):
        yaw, conf, peer, area = [], [], [], []
        for ra, rb in views:
            crops, shares = [], []
            for rgb in (ra, rb):
                try:
                    m = object_from_box(rgb, margin=margin)
                    crops.append(crop_mask(rgb, m))
                    shares.append(float((m > 0).mean()))
                except CirclatError:
                    crops.append(rgb)
                    shares.append(0.0)
            r = est.estimate([crops[0]], [crops[1]])
            yaw.append(float(r.yaw[0]))
            conf.append(float(r.confidence[0]))
            peer.append(peer_agreement(yaw[-1], [tuple(crops)])[0])
            area.append(min(shares) / max(shares) if max(shares) > 0 else 0.0)
        y, c, f, ar = map(np.array, (yaw, conf, peer, area))
        report(f"grabcut {margin}", truth, y, c)
        report(f"grabcut {margin} + peer", truth, y, c * f)
        for q in (1, 2, 4, 8):
            report(f"grabcut {margin} + peer * area^{q}", truth, y, c * f * ar**q)


if __name__ == "__main__":
    main()
