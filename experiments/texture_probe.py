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

"""Which backgrounds does a centred-preset model fail on? (issue 10.)

    python3 scripts/texture_probe.py MODEL.pt [MODEL.pt ...] --coil COIL20_DIR [--pairs 150] [--seed 0]

Robot-level pairs of unseen COIL-20 objects 11-20 (the bench's ``coil_pairs``), the background of
every view drawn from one bank at a time: each of the bench's five test photographs alone, all five
(the bench), the training bank (photographs, procedural and structured textures, as stage 3 trained
on) and its 14 photographs alone. Per bank and model: eq. 7 as written (one pass, the model's own
mask) and the mask head's IoU against the true mask (median / p10 over both views).
"""

import argparse

import numpy as np
import torch

from ros2_circlat.angles import angle_error_summary, shift_to_angle, wrap_pi
from ros2_circlat.bench.robustness import coil_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.textures import TEST_TEXTURES, TRAIN_TEXTURES, coil_sources, texture_bank
from ros2_circlat.model import circular_similarity
from ros2_circlat.preprocess import fit_image, to_tensor


@torch.no_grad()
def score(model, pairs) -> tuple[dict, np.ndarray]:
    zs, ious = [], []
    for ims, masks in ((pairs.ref, pairs.ref_mask), (pairs.cur, pairs.cur_mask)):
        x = model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))
        pf, c, r = model.encoder.inference_placement(x)
        zs.append(model.encoder._polar_latent(x, pf, c, r))
        t = torch.nn.functional.adaptive_avg_pool2d(torch.from_numpy(masks).float()[:, None], x.shape[-1]) > 0.5
        p = pf > 0.5
        ious.append(((p & t).sum((1, 2, 3)).float() / (p | t).sum((1, 2, 3)).float().clamp_min(1)).numpy())
    sim = circular_similarity(zs[0], zs[1], centre=False).numpy()
    yaw = wrap_pi(shift_to_angle(sim.argmax(1), model.cfg.R))
    return angle_error_summary(pairs.alpha, yaw), np.concatenate(ious)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--coil", required=True)
    ap.add_argument("--pairs", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    torch.set_num_threads(2)
    models = [load_checkpoint(m)[0] for m in a.models]
    srcs = coil_sources(a.coil, objects=list(range(11, 21)))
    test = texture_bank("test")
    train = texture_bank("train", n_procedural=64, n_structured=96)
    banks = {n: test[i : i + 1] for i, n in enumerate(TEST_TEXTURES)}
    banks["all five (the bench)"] = test
    banks["training bank"] = train
    banks["its 14 photographs"] = train[: len(TRAIN_TEXTURES)]
    print(f"robot level, COIL-20 11-20, {a.pairs} pairs per bank, seed {a.seed}: E_2pi / E_pi (eq. 7), IoU med / p10")
    print("| background | " + " | ".join(a.models) + " |")
    print("|---|" + "---|" * len(a.models))
    for name, bank in banks.items():
        pairs = coil_pairs(srcs, ROBOT, a.pairs, a.seed, bank)
        cells = []
        for m in models:
            e, iou = score(m, pairs)
            cells.append(f"{e['E_2pi']:.4f} / {e['E_pi']:.4f}, IoU {np.median(iou):.3f} / {np.percentile(iou, 10):.3f}")
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
