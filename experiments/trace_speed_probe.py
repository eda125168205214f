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

"""What the node's encoder variants cost (issue 12's 60 Hz target): the plain TorchScript trace
(the node's encoder until 2026-12-17), the channels-last frozen trace (its default since), and the
latter with ``parallel_pair`` (a pair's two images on two threads), at one intra-op thread (the
node's ``threads:=0`` on 2 cores), batch 1 and batch 2, alternating, median of ``--rounds`` rounds of
``--repeats`` calls each; and how far each is from the eager latents.

    python3 scripts/trace_speed_probe.py models/circlat_robust.pt
"""

import argparse
import time

import numpy as np
import torch

from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.estimator import Estimator, _Encode, traced_encoder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=200)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    model, _ = load_checkpoint(a.checkpoint)
    model.eval()
    s, c = model.cfg.image_size, model.cfg.channels
    x1, x2 = torch.rand(1, c, s, s), torch.rand(2, c, s, s)
    with torch.no_grad():
        plain = torch.jit.trace(_Encode(model), x2, check_trace=False)
        fast, variant = traced_encoder(model)
        assert fast is not None
        want = model.encode_latents(x2)
        print(
            f"{variant}: max |z - eager| {float((fast(x2) - want).abs().max()):.2e} (latents up to "
            f"{float(want.abs().max()):.1f}); plain trace {float((plain(x2) - want).abs().max()):.2e}"
        )
    par = Estimator(None, model=model, parallel_pair=True)
    cands = {
        ("plain trace", 1): lambda: plain(x1),
        ("plain trace", 2): lambda: plain(x2),
        (variant, 1): lambda: fast(x1),
        (variant, 2): lambda: fast(x2),
        (variant + ", parallel_pair", 2): lambda: par._run_encoder(x2),
    }
    times: dict = {k: [] for k in cands}
    with torch.inference_mode():
        for _ in range(a.rounds):
            for k, fn in cands.items():
                for _ in range(10):
                    fn()
                ts = []
                for _ in range(a.repeats):
                    t0 = time.perf_counter()
                    fn()
                    ts.append(time.perf_counter() - t0)
                times[k].append(float(np.median(ts)) * 1e3)
    par.close()
    print(f"\n{a.threads} thread(s), median of {a.rounds} rounds x {a.repeats} calls\n")
    print("| encoder | batch | median ms | rounds |")
    print("|---|---|---|---|")
    for (name, b), ts in times.items():
        print(f"| {name} | {b} | {np.median(ts):.2f} | {', '.join(f'{t:.2f}' for t in ts)} |")


if __name__ == "__main__":
    main()
