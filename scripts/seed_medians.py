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

"""Medians over repeated `circlat bench robustness` runs: python3 scripts/seed_medians.py DIR [DIR ...]."""

import json
import statistics
import sys
from pathlib import Path

runs = [json.loads((Path(d) / "robustness.json").read_text()) for d in sys.argv[1:]]
print(f"median of {len(runs)} runs (seeds {[r['seed'] for r in runs]}), eq. 7, E_2pi / E_pi; AUROC of the first model")
for ds in runs[0]["datasets"]:
    for i, row in enumerate(runs[0]["datasets"][ds]):
        for m in row["methods"]:
            vals = [r["datasets"][ds][i]["methods"][m] for r in runs]
            e2 = statistics.median(v["eq7"]["E_2pi"] for v in vals)
            ep = statistics.median(v["eq7"]["E_pi"] for v in vals)
            au = [v["confidence"]["auroc_within_10"] for v in vals if "confidence" in v]
            au = [a for a in au if a == a]
            extra = f"  AUROC {statistics.median(au):.3f}" if au else ""
            print(f"{ds:9s} {row['family']:8s} {row['level']:10s} {m:22s} {e2:.4f} / {ep:.4f}{extra}")
