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

"""Per-method medians over seeds of one `circlat bench robustness` row, both readouts side by side.

    python3 scripts/robot_medians.py runs/rbf_seed0 runs/rbf_seed1 ... [--family robot] [--level LEVEL]
        [--dataset coil20]

For every method of the runs: E_2pi / E_pi of eq. 7 as written ("eq7") and of the node's readout
("subbin": with ``verify_window`` the peak within the chosen candidate's window), the median over the
runs and each run's E_pi, and the median AUROC of the published confidence for "within 10 degrees", of
the yaw and of the grasp angle (pi-folded: a flip is right there), over the runs that have one (a run
whose every pair was within 10 degrees has none).
"""

import argparse
import json
import statistics
from pathlib import Path

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("runs", nargs="+")
ap.add_argument("--family", default="robot")
ap.add_argument("--level", help="the family's level (default: its first), e.g. coffee in 'robot backgrounds'")
ap.add_argument("--dataset", default="coil20")
a = ap.parse_args()
rows: dict[str, dict[str, list]] = {}
for run in a.runs:
    d = json.loads((Path(run) / "robustness.json").read_text())
    row = next(r for r in d["datasets"][a.dataset] if r["family"] == a.family and a.level in (None, r["level"]))
    for name, m in row["methods"].items():
        r = rows.setdefault(name, {})
        for readout in ("eq7", "subbin"):
            if readout in m:
                r.setdefault(readout, []).append((m[readout]["E_2pi"], m[readout]["E_pi"]))
        if "confidence" in m:
            r.setdefault("auroc", []).append(m["confidence"]["auroc_within_10"])
            r.setdefault("auroc_grasp", []).append(m["confidence"].get("auroc_grasp_within_10", float("nan")))
print(
    f"| {a.dataset}, {a.family}{', ' + a.level if a.level else ''}, {len(a.runs)} runs | "
    "eq. 7 as written, E_2pi / E_pi (median) | E_pi per run | "
    "node's readout, E_2pi / E_pi (median) | E_pi per run | AUROC (median) | AUROC, grasp (median) |"
)
print("|---|---|---|---|---|---|---|")
for name, r in rows.items():
    cells = []
    for readout in ("eq7", "subbin"):
        v = r.get(readout)
        if not v:
            cells += ["", ""]
            continue
        cells.append(f"{statistics.median(x[0] for x in v):.4f} / {statistics.median(x[1] for x in v):.4f}")
        cells.append(", ".join(f"{x[1]:.4f}" for x in v))
    # a run whose every pair was within 10 degrees has no AUROC (nan): the median is over the others
    for key in ("auroc", "auroc_grasp"):
        aus = [x for x in r.get(key, []) if x == x]
        au = f"{statistics.median(aus):.3f}" if aus else ""
        if len(aus) < len(r.get(key, [])):
            au += f" ({len(r[key]) - len(aus)} run(s) without one left out)"
        cells.append(au)
    print(f"| {name} | " + " | ".join(cells) + " |")
