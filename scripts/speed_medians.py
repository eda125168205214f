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

"""Medians over repeated `circlat bench speed --json` runs, one Markdown table.

    python3 scripts/speed_medians.py runs/speed_1.json runs/speed_2.json runs/speed_3.json

Per row: the median of the runs' medians, of their p95s, each run's median, and for the node rows
answered/sent of every run.
"""

import json
import math
import statistics
import sys

if len(sys.argv) < 2:
    sys.exit(__doc__)
per: dict[str, list[dict]] = {}
for f in sys.argv[1:]:
    with open(f) as fh:
        for r in json.load(fh)["rows"]:
            per.setdefault(r["what"], []).append(r)
print(f"{len(sys.argv) - 1} runs: " + ", ".join(sys.argv[1:]))
print("| measurement | median ms | p95 ms | runs (median ms) | answered |")
print("|---|---|---|---|---|")
for what, rs in per.items():
    med = statistics.median(r["median_ms"] for r in rs)
    p95s = [r["p95_ms"] for r in rs if r.get("p95_ms") is not None and not math.isnan(r["p95_ms"])]
    p95 = f"{statistics.median(p95s):.2f}" if p95s else ""
    ans = ", ".join(f"{r['answered']}/{r['sent']}" for r in rs) if "answered" in rs[0] else ""
    runs = ", ".join(f"{r['median_ms']:.2f}" for r in rs)
    print(f"| {what.strip()} | {med:.2f} | {p95} | {runs} | {ans} |")
