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


"""Probe: can the accurate path flag more of its half-turn flips? Per pair (the default model, the
accurate path): the winner's registration cosine and that of its half turn registered afresh
(appearance: the masked, normalised image), and the silhouettes' agreement at the winner and at its
half turn (what ``ambiguous`` compares today, with no margin). Rules: flag also where the half turn
registers within a margin of the winner, or where the silhouettes fit it within a margin.

python3 experiments/half_turn_margin_probe.py demo | coil | SCENES   (SCENES: the renderer's mask crops)"""

import math
import sys

import numpy as np
import torch
import torch.nn.functional as F

from ros2_circlat.accuracy import ACCURATE_SETTINGS
from ros2_circlat.angles import wrap_pi
from ros2_circlat.estimator import Estimator
from ros2_circlat.registration import register, verified_latents


def scores(est: Estimator, ref, cur) -> np.ndarray:
    """(n, 4): registration cosine at the winner, at its half turn; silhouette agreement at both."""
    x = est.model.normalise(est._inputs(list(ref) + list(cur)))
    enc, n, out = est.model.encoder, len(ref), []
    inf = est.cfg.inference
    with torch.inference_mode():
        for i in range(0, n, 8):
            xa, xb = x[i : min(i + 8, n)], x[n + i : n + min(i + 8, n)]
            _, _, info = verified_latents(enc, xa, xb, inf.verify_candidates, inf.verify_fourier_mellin)
            xx = torch.cat([xa, xb])
            pf, c, r = enc.inference_placement(xx)
            m = len(xa)
            (f_a, f_b), (c_a, c_b), (r_a, r_b) = (v.split(m) for v in (enc._features(xx, pf), c, r))
            g_a, g_b = F.avg_pool2d(f_a, 2), F.avg_pool2d(f_b, 2)
            shift = info["candidates"][torch.arange(m), info["chosen"]]
            ang = enc.cfg.polar_sign * shift.to(xa.dtype) * (2 * math.pi / enc.cfg.R)
            s_win = register(g_a, g_b, c_a, c_b, r_b / r_a, ang)[2]
            s_half = register(g_a, g_b, c_a, c_b, r_b / r_a, ang + math.pi)[2]
            out.append(
                np.stack(
                    [s_win.numpy(), s_half.numpy(), info["agreement"].numpy(), info["half_turn_agreement"].numpy()], 1
                )
            )
    return np.concatenate(out)


def report(name: str, est: Estimator, ref, cur, truth) -> None:
    r = est.estimate(list(ref), list(cur))
    amb = np.asarray(r.ambiguous, bool)
    d = np.abs(wrap_pi(np.asarray(r.yaw, float) - np.asarray(truth)))
    flip, right = d > math.pi / 2, d < math.radians(10)
    S = scores(est, ref, cur)
    print(
        f"{name}: {len(d)} pairs, flips {flip.sum()} (flagged {np.sum(flip & amb)}), "
        f"right flagged {amb[right].mean():.3f}"
    )
    for label, col in (("registration", 0), ("silhouettes", 2)):
        for mg in (0.0, 0.005, 0.01, 0.02):
            new = amb | (S[:, col + 1] >= S[:, col] - mg)
            print(f"  {label} within {mg}: flips flagged {np.sum(flip & new)}, right flagged {new[right].mean():.3f}")


def main() -> None:
    est = Estimator("models/circlat_robust.pt", **ACCURATE_SETTINGS)
    what = sys.argv[1]
    if what == "demo":
        from ros2_circlat.bag.read import iter_triples
        from ros2_circlat.imaging import level_range

        T = [
            t
            for t in iter_triples("bags/synth_n5_pairs")
            if min(level_range(t.reference), level_range(t.current)) >= 12
        ]
        report("demo bag", est, [t.reference for t in T], [t.current for t in T], [t.yaw for t in T])
    elif what == "coil":
        from ros2_circlat.bench.robustness import coil_pairs, level_bank
        from ros2_circlat.data.perturb import sweep_families
        from ros2_circlat.data.textures import coil_sources, texture_bank

        p = sweep_families()["robot"][0][1]
        srcs = coil_sources(sys.argv[2] if len(sys.argv) > 2 else "../shared/data/coil-20", objects=list(range(1, 11)))
        for seed in (1000, 2000):
            pairs = coil_pairs(srcs, p, 300, seed, level_bank(texture_bank("test"), p))
            report(f"COIL-20 1-10 robot seed {seed}", est, pairs.ref, pairs.cur, pairs.alpha)
    else:
        from ros2_circlat.data.scenes import load_scenes, read_view
        from ros2_circlat.imaging import crop_mask

        ref, cur, t = [], [], []
        for s in load_scenes(what)["scenes"]:
            v = {k: read_view(what, s["scene"], k) for k in "ab"}
            if all((v[k][2] == 1).any() for k in "ab"):
                ref.append(crop_mask(v["a"][0], (v["a"][2] == 1).astype(np.uint8) * 255))
                cur.append(crop_mask(v["b"][0], (v["b"][2] == 1).astype(np.uint8) * 255))
                t.append(float(s["yaw"]))
        report(what, est, ref, cur, t)


if __name__ == "__main__":
    main()
