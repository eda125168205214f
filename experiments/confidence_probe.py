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

"""Would other signals make the confidence separate right from wrong at the robot level? (issue 10's
AUROC >= 0.95.) For an object-centred model with the quarter-turn mask average (``mask_rotations:=4``,
the node's better setting), per pair: the published confidence (posterior mass within 10 degrees), the
peak cosine, the agreement of the 16 estimates from the 4 x 4 single-rotation masks (resultant length
and mean deviation from the published yaw), the mask head's fuzziness and the spread of its 4 rotated
masks (the worse of the two views), and the two views' mask-area ratio. Each is rated alone (AUROC
for "within 10 degrees" on unseen objects), then logistic combinations fitted on the training objects'
pairs and rated on the unseen objects' pairs, per seed.

    python3 scripts/confidence_probe.py models/circlat_robust.pt --coil ../shared/data/coil-20
"""

import argparse

import numpy as np
import torch

from ros2_circlat.angles import wrap_pi
from ros2_circlat.bench.robustness import auroc, coil_pairs
from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT
from ros2_circlat.data.textures import coil_sources, parse_objects, texture_bank
from ros2_circlat.inverse import estimate_from_similarity
from ros2_circlat.model import circular_similarity
from ros2_circlat.preprocess import fit_image, to_tensor


@torch.no_grad()
def view_features(model, ims) -> tuple[list[torch.Tensor], np.ndarray, np.ndarray, np.ndarray]:
    """Latents from each single-rotation mask (4) and from their average (the 5th, mask_rotations:=4),
    the averaged mask's fuzziness and the rotated masks' spread (per unit of mask area), the area."""
    enc = model.encoder
    x = model.normalise(to_tensor(np.stack([fit_image(im, model.cfg) for im in ims])))
    pk = enc.rotated_mask_probabilities(x, 4)
    pm = pk.mean(0)
    zs = [enc.latent_from_mask(x, m) for m in [*pk, pm]]
    area = pm.sum((1, 2, 3))
    fuzz = (pm * (1 - pm)).sum((1, 2, 3)) / area.clamp_min(1)
    spread = pk.std(0).sum((1, 2, 3)) / area.clamp_min(1)
    return zs, fuzz.numpy(), spread.numpy(), area.numpy()


def pair_features(model, pairs) -> tuple[dict, np.ndarray]:
    (zr, fr, sr, ar), (zc, fc, sc, ac) = view_features(model, pairs.ref), view_features(model, pairs.cur)
    res = estimate_from_similarity(circular_similarity(zr[4], zc[4]).numpy().astype(np.float64))
    yk = np.array(
        [
            estimate_from_similarity(circular_similarity(zr[i], zc[j]).numpy().astype(np.float64)).yaw
            for i in range(4)
            for j in range(4)
        ]
    )
    ok = np.degrees(np.abs(wrap_pi(res.yaw - pairs.alpha))) <= 10
    feats = {
        "confidence (published)": res.confidence,
        "peak cosine": res.peak,
        "agreement of 16 estimates": np.abs(np.exp(1j * yk).mean(0)),
        "- mean deviation of 16 estimates": -np.abs(wrap_pi(yk - res.yaw[None])).mean(0),
        "- mask fuzziness": -np.maximum(fr, fc),
        "- rotated-mask spread": -np.maximum(sr, sc),
        "- area ratio": -np.abs(np.log(ar / ac)),
    }
    return feats, ok


def fit_logistic(X: np.ndarray, y: np.ndarray, l2: float = 1e-2, steps: int = 3000):
    mu, sd = X.mean(0), X.std(0) + 1e-9
    Z = np.c_[(X - mu) / sd, np.ones(len(X))]
    w = np.zeros(Z.shape[1])
    for _ in range(steps):
        p = 1 / (1 + np.exp(-Z @ w))
        w -= Z.T @ (p - y) / len(y) + l2 * np.r_[w[:-1], 0]
    return lambda X: np.c_[(X - mu) / sd, np.ones(len(X))] @ w


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("--coil", required=True)
    ap.add_argument("--fit-objects", default="1-10", help="COIL-20 objects whose pairs fit the combinations")
    ap.add_argument("--test-objects", default="11-20")
    ap.add_argument("--fit-seeds", default="10,11,12,13")
    ap.add_argument("--test-seeds", default="0,1,2,3")
    ap.add_argument("--pairs", type=int, default=200)
    a = ap.parse_args()
    torch.set_num_threads(2)
    model, _ = load_checkpoint(a.model)
    model.eval()
    bank = texture_bank("test")
    runs = {}
    for split, objs, seeds in (("fit", a.fit_objects, a.fit_seeds), ("test", a.test_objects, a.test_seeds)):
        srcs = coil_sources(a.coil, objects=parse_objects(objs))
        runs[split] = [pair_features(model, coil_pairs(srcs, ROBOT, a.pairs, int(s), bank)) for s in seeds.split(",")]
    names = list(runs["test"][0][0])
    print(f"{a.model}, mask_rotations:=4, robot level, {a.pairs} pairs per seed; AUROC for 'within 10 deg'")
    print(f"unseen COIL-20 objects {a.test_objects}, seeds {a.test_seeds}; combinations fitted on {a.fit_objects}\n")
    print("| score | AUROC per seed | median |")
    print("|---|---|---|")
    for n in names:
        per = [auroc(f[n], ok) for f, ok in runs["test"]]
        print(f"| {n} | {', '.join(f'{v:.3f}' for v in per)} | {np.median(per):.3f} |")
    for keys in (names[:2], names[:2] + names[3:4], names):
        X = np.concatenate([np.stack([f[k] for k in keys], 1) for f, _ in runs["fit"]])
        y = np.concatenate([ok for _, ok in runs["fit"]]).astype(float)
        score = fit_logistic(X, y)
        per = [auroc(score(np.stack([f[k] for k in keys], 1)), ok) for f, ok in runs["test"]]
        print(f"| logistic: {' + '.join(keys)} | {', '.join(f'{v:.3f}' for v in per)} | {np.median(per):.3f} |")
    err = [float(np.mean(1 - ok)) for _, ok in runs["test"]]
    print(f"\npairs not within 10 deg per seed: {', '.join(f'{v:.3f}' for v in err)}")


if __name__ == "__main__":
    main()
