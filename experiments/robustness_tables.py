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

"""The model card's robustness tables from one `circlat bench robustness` output folder.

    python3 scripts/robustness_tables.py docs/robustness [SEED_DIR ...]

Headline rows per dataset (eq. 7 as written, E_2pi / E_pi), the crop-mode rows at the robot level and
the confidence of the first model (and of its mask_rotations column); with SEED_DIRs (runs of the same
models with --families robot,... and other seeds) also the median over them of every headline row they
all have, and of the AUROC.
"""

import json
import statistics
import sys
from pathlib import Path

ROWS = [
    ("clean", "none"),
    ("offset", "10 %"),
    ("offset", "20 %"),
    ("scale", "+-15 %"),
    ("light", "gain +-0.4, gamma 0.70-1.40"),
    ("noise", "sigma 12"),
    ("jpeg", "quality 20"),
    ("background", "texture"),
    ("background", "texture + 3 distractors"),
    ("occlusion", "20 %"),
    ("robot", "robot"),
]
PEERS = ["polar correlation", "Fourier-Mellin"]


def cell(entry, key="eq7"):
    return f"{entry[key]['E_2pi']:.4f} / {entry[key]['E_pi']:.4f}"


def main(out: str, seeds: list[str]) -> None:
    res = json.loads((Path(out) / "robustness.json").read_text())
    runs = [json.loads((Path(d) / "robustness.json").read_text()) for d in seeds]
    for ds, rows in res["datasets"].items():
        names = list(rows[0]["methods"])
        cols = [m for m in names if "crop:=" not in m]
        cols = [m for m in cols if m not in PEERS and m != "moments"] + PEERS
        print(f"\n### {ds}: {res['n_pairs']} pairs per level, seed {res['seed']}")
        if res.get("excluded_objects", {}).get(ds):
            print("left out: " + ", ".join(res["excluded_objects"][ds]))
        print("| level | " + " | ".join(cols) + " |")
        print("|---|" + "---|" * len(cols))
        by = {(r["family"], r["level"]): r for r in rows}
        for key in ROWS:
            if key in by:
                print(f"| {key[0]} {key[1]} | " + " | ".join(cell(by[key]["methods"][m]) for m in cols) + " |")
        if runs:  # the median over the seed runs of every headline row they all have
            print(f"\nmedian of seeds {[r['seed'] for r in runs]}:\n| level | " + " | ".join(cols) + " |")
            print("|---|" + "---|" * len(cols))
            for key in ROWS:
                found = [
                    next((r for r in run["datasets"][ds] if (r["family"], r["level"]) == key), None) for run in runs
                ]
                if any(f is None for f in found):
                    continue
                med = []
                for m in cols:
                    vals = [f["methods"][m] for f in found if m in f["methods"]]
                    med.append(
                        "-"
                        if not vals
                        else f"{statistics.median(v['eq7']['E_2pi'] for v in vals):.4f} / "
                        f"{statistics.median(v['eq7']['E_pi'] for v in vals):.4f}"
                    )
                print(f"| {key[0]} {key[1]} | " + " | ".join(med) + " |")
        robot = by[("robot", "robot")]["methods"]
        print("\n| robot level, crop modes | E_2pi / E_pi |\n|---|---|")
        for m in names:
            if "crop:=" in m:
                print(f"| {m} | {cell(robot[m])} |")
        for m in [n for n in names if "confidence" in robot[n]]:  # the first model (and its rotations)
            c = robot[m]["confidence"]
            auroc = f"AUROC {c['auroc_within_10']:.3f} (peak {c['auroc_peak_within_10']:.3f})"
            keep = f"most confident 90 % {c['keep_90']['E_pi']:.4f}, 50 % {c['keep_50']['E_pi']:.4f}"
            print(f"\nconfidence of {m!r} (robot): {auroc}, E_pi of all {robot[m]['subbin']['E_pi']:.4f}, {keep}")
            if runs:
                robots = [next(r for r in run["datasets"][ds] if r["family"] == "robot")["methods"] for run in runs]
                au = [rm[m]["confidence"]["auroc_within_10"] for rm in robots if "confidence" in rm.get(m, {})]
                if au:
                    print(f"AUROC median of seeds: {statistics.median(au):.3f}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
