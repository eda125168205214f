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

"""More training objects, the same test objects: BASE (a pose set, its folds kept) plus every object
of EXTRA as training-only objects (named ``PREFIX<name>``), leaving out the EXTRA objects made from a
mesh that one of BASE's test objects is made from (read from each scan's synth.yaml), so that no test
shape is ever trained on.

    python3 scripts/merge_posesets.py runs/apc72/N3 runs/scans72_side runs/apc_s1_240/N3 runs/scans_s1_240 \
        runs/apc72_more/N3
"""

import argparse
from pathlib import Path

import numpy as np
import yaml

from ros2_circlat.data.poseset import PoseSet, load_poseset


def meshes(scan_dir: str) -> dict[str, str]:
    """{object name: its mesh (urdf)} from a `circlat data synth-scans` folder."""
    spec = yaml.safe_load((Path(scan_dir) / "synth.yaml").read_text())
    return {o["name"]: o["urdf"] for o in spec["objects"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("base")
    ap.add_argument("base_scans")
    ap.add_argument("extra")
    ap.add_argument("extra_scans")
    ap.add_argument("dst")
    ap.add_argument("--prefix", default="x_")
    a = ap.parse_args()
    base, extra = load_poseset(a.base), load_poseset(a.extra)
    if extra.images.shape[1:] != base.images.shape[1:]:
        shapes = f"{extra.images.shape[1:]} differ from {a.base}'s {base.images.shape[1:]}"
        raise SystemExit(f"error: {a.extra} images {shapes}")
    test = {n for f in base.folds for n in f}
    banned = {meshes(a.base_scans)[n] for n in test}
    extra_mesh = meshes(a.extra_scans)
    keep = [i for i, n in enumerate(extra.objects) if extra_mesh[n] not in banned]
    names = list(base.objects) + [a.prefix + extra.objects[i] for i in keep]
    meta = {**base.meta, "merged_from": [a.base, a.extra], "extra_objects_left_out": len(extra.objects) - len(keep)}
    merged = PoseSet(np.concatenate([base.images, extra.images[keep]]), names, base.name + "+more", base.folds, meta)
    merged.save(a.dst)
    print(
        f"wrote {a.dst}: {len(base.objects)} + {len(keep)} objects ({len(extra.objects) - len(keep)} of {a.extra} "
        f"left out: made from a test object's mesh), test objects {len(test)} as in {a.base}"
    )


if __name__ == "__main__":
    main()
