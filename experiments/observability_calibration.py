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

"""Where to put a side model's ``observable_min``, from its training split only: the observability
(``inverse.observability``) of the training bodies of revolution' views (objects named ``*rev_*``, as
``synth-scans --revolution`` names them, merged in by ``scripts/merge_posesets.py``) against that of
the training split's catalogue objects. No test object is read.

    python3 scripts/observability_calibration.py runs/n2_rev/model.pt --data runs/apc72_rev_n2/N2
"""

import argparse

import numpy as np
import torch

from ros2_circlat.data.poseset import load_poseset
from ros2_circlat.estimator import Estimator
from ros2_circlat.inverse import observability


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("--data", required=True, help="the pose set the model was trained on (fold 0)")
    ap.add_argument("--rev-pose-step", type=int, default=24, help="every N-th pose of a body of revolution")
    ap.add_argument("--object-step", type=int, default=5, help="every N-th catalogue object ...")
    ap.add_argument("--pose-step", type=int, default=6, help="... at every N-th pose")
    a = ap.parse_args()
    torch.set_num_threads(2)
    ps = load_poseset(a.data)
    train, _test = ps.split(0)
    est = Estimator(a.model)
    rev = [i for i in train if "rev_" in ps.objects[i]]
    cat = [i for i in train if "rev_" not in ps.objects[i]][:: a.object_step]
    if not rev:
        raise SystemExit(f"{a.data}: no training object is named *rev_*: no body of revolution to calibrate on.")

    def obs(objs, step):
        return np.concatenate([observability(est.encode(list(ps.images[i, ::step]))) for i in objs])

    r, c = obs(rev, a.rev_pose_step), obs(cat, a.pose_step)
    per = c.reshape(len(cat), -1)
    print(f"{a.model} on the training split of {a.data}:")
    p99 = np.percentile(r, 99)
    print(f"  bodies of revolution: {len(rev)} objects, {len(r)} views: max {r.max():.3f}, p99 {p99:.3f}")
    print(f"  catalogue objects: {len(cat)} objects, {len(c)} views: min {c.min():.3f}, p1 {np.percentile(c, 1):.3f}")
    gap = "separated" if r.max() < c.min() else "OVERLAP"
    print(f"  {gap}; the midpoint of max and min: {(r.max() + c.min()) / 2:.3f}")
    low = [f"{ps.objects[i]} {per[j].min():.3f}" for j, i in enumerate(cat) if per[j].min() <= r.max()]
    print(f"  catalogue objects with a view at or under the revolution max: {', '.join(low) or 'none'}")
    print(f"  catalogue views flagged at the revolution max: {(c <= r.max()).mean():.1%}")


if __name__ == "__main__":
    main()
