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

"""Would ONNX Runtime run the encoder faster than torch on this CPU? (issue 12's 60 Hz target; the
node's ``runtime:=onnx`` grew from it: ``estimator.onnx_encoder``.) Exports a checkpoint's encoder
(normalisation included) to ONNX, checks its
latents against torch's on real COIL-20 views at the robot level, and times one pair (batch 2) and
one image (batch 1) with torch's TorchScript trace (the node's default) and with ONNX Runtime, at 1
and 2 threads, alternating, median of ``--rounds`` rounds of ``--repeats`` calls each.

    pip install onnx onnxruntime
    python3 experiments/onnx_speed_probe.py models/circlat_robust.pt --coil ../shared/data/coil-20

The export is the node's (``estimator.export_onnx``, which notes the trap of the polar grid buffer);
the sessions here spin between calls (ONNX Runtime's default), the node's do not.
"""

import argparse
import glob
import time

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from ros2_circlat.checkpoint import load_checkpoint
from ros2_circlat.data.perturb import ROBOT, render
from ros2_circlat.data.textures import make_sources, texture_bank
from ros2_circlat.estimator import export_onnx, traced_encoder


def robot_views(coil: str, n: int = 16, size: int = 64) -> torch.Tensor:
    files = sorted(glob.glob(f"{coil}/obj1[1-9]__*.png"))[:: max(1, 648 // n)][:n]
    ims = np.stack([cv2.cvtColor(cv2.imread(f), cv2.COLOR_BGR2RGB) for f in files])
    src, msk = make_sources(ims, pad=1.6)
    g = torch.Generator().manual_seed(0)
    v = render(src, msk, torch.rand(len(src), generator=g) * 2 * np.pi, ROBOT, 2 * size, g, texture_bank("test"))
    return F.avg_pool2d(v.images, 2).float().contiguous()


def median_ms(f, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts) * 1e3)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--coil", required=True, help="COIL-20 folder (objK__i.png)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=50)
    args = ap.parse_args()
    import onnxruntime as ort

    model, _ = load_checkpoint(args.checkpoint, "cpu")
    model.eval()
    cfg = model.cfg
    graph = export_onnx(model)  # what the node's runtime:=onnx runs
    traced, _ = traced_encoder(model)  # the node's default
    assert traced is not None, "the TorchScript trace failed"
    views = robot_views(args.coil, size=cfg.image_size)
    sessions = {}
    for th in (1, 2):
        so = ort.SessionOptions()
        so.intra_op_num_threads, so.inter_op_num_threads = th, 1
        sessions[th] = ort.InferenceSession(graph, so, providers=["CPUExecutionProvider"])
    with torch.inference_mode():
        z_t = model.encode(views).numpy()
    z_o = sessions[2].run(None, {"x": views.numpy()})[0]
    print(
        f"{len(views)} robot-level COIL-20 views: latents max |torch - onnxruntime| "
        f"{np.abs(z_t - z_o).max():.2e} (latents up to {np.abs(z_t).max():.2f})\n"
    )
    print("| threads | batch | torch trace ms | onnxruntime ms | ratio |")
    print("|---|---|---|---|---|")
    for th in (1, 2):
        torch.set_num_threads(th)
        for b in (2, 1):
            x, xn = views[:b], views[:b].numpy()
            rt, ro = [], []
            with torch.inference_mode():
                for _ in range(5):  # warm-up: TorchScript profiles its first calls
                    traced(x)
                    sessions[th].run(None, {"x": xn})
                for _ in range(args.rounds):
                    rt.append(median_ms(lambda x=x: traced(x), args.repeats))
                    ro.append(median_ms(lambda xn=xn, th=th: sessions[th].run(None, {"x": xn}), args.repeats))
            t, o = float(np.median(rt)), float(np.median(ro))
            print(f"| {th} | {b} | {t:.2f} | {o:.2f} | {t / o:.2f} |")


if __name__ == "__main__":
    main()
