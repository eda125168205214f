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

"""Does eq. 7's confidence flag objects whose yaw cannot be seen? Pairs of views of held-out bodies of
revolution (``circlat data synth-scans --objects 0 --revolution N``: every pose the same view, so any
answer is a guess) against pairs of the pose set's test objects, per model: the confidence's median and
quantiles on each, the share of pairs under thresholds, and the AUROC with which a low confidence picks
out the bodies of revolution.

    python3 scripts/revolution_probe.py --data runs/apc72_n4/N4 --revolution runs/apc_rev_test/N4 \\
        models/circlat_n4.pt runs/n4_rev/model.pt
"""

import argparse

import numpy as np
import torch

from ros2_circlat.bench.robustness import auroc
from ros2_circlat.data.poseset import load_poseset
from ros2_circlat.estimator import Estimator
from ros2_circlat.inverse import inverse_estimate


def pair_confidences(est: Estimator, images: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
    """images (objects, poses, h, w, c) -> the published confidences and the unobservable flags of
    every pair of the poses 0, step, 2 step, ... of each object."""
    conf, flags = [], []
    for obj in images:
        idx = np.arange(0, obj.shape[0], step)
        z = est.encode(list(obj[idx]))
        a, b = np.meshgrid(np.arange(len(idx)), np.arange(len(idx)), indexing="ij")
        res = inverse_estimate(
            z[a.ravel()], z[b.ravel()], temperature=est.temperature, observable_min=est.cfg.inference.observable_min
        )  # as the node calls it: the checkpoint's observability check included
        conf.append(res.confidence)
        flags.append(res.unobservable)
    return np.concatenate(conf), np.concatenate(flags)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("models", nargs="+")
    ap.add_argument("--data", required=True, help="a pose set; its fold-0 test objects are the observable ones")
    ap.add_argument("--revolution", required=True, help="a pose set of bodies of revolution only")
    ap.add_argument("--step", type=int, default=3, help="every step-th pose of the test objects")
    args = ap.parse_args()
    torch.set_num_threads(2)
    ps, rev = load_poseset(args.data), load_poseset(args.revolution)
    test = ps.images[ps.object_indices(ps.folds[0])]
    print(
        f"{len(ps.folds[0])} test objects of {args.data} (every {args.step}th pose, all pairs); "
        f"{len(rev.objects)} bodies of revolution of {args.revolution} (all pose pairs)\n"
    )
    print(
        "| model | confidence, test objects: p10 / median | bodies of revolution: median / p90 |"
        " test pairs < 0.5 | revolution pairs < 0.5 | AUROC (low confidence = revolution) |"
        " observable_min | flagged unobservable: test pairs / revolution pairs |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for path in args.models:
        est = Estimator(path)
        ct, ft = pair_confidences(est, test, args.step)
        cr, fr = pair_confidences(est, rev.images, 1)
        area = auroc(-np.concatenate([cr, ct]), np.arange(len(cr) + len(ct)) < len(cr))  # low = revolution
        print(
            f"| {path} | {np.percentile(ct, 10):.3f} / {np.median(ct):.3f} | {np.median(cr):.3f} / "
            f"{np.percentile(cr, 90):.3f} | {np.mean(ct < 0.5):.3f} | {np.mean(cr < 0.5):.3f} | "
            f"{area:.3f} | {est.cfg.inference.observable_min:g} | {np.mean(ft):.4f} / {np.mean(fr):.3f} |"
        )


if __name__ == "__main__":
    main()
