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

"""``circlat library``: the object library of the node's library mode (section 4): build, evaluate.

The handlers parse arguments and call typed library functions, imported only when the command
runs (so ``circlat data ...`` never imports rclpy)."""

from __future__ import annotations

from .argtypes import positive_float


def _library_build(a):
    from ..data.scans import is_scan_folder, library_from_folder, read_scan_views
    from ..estimator import Estimator
    from ..library import build_scan_library, model_fingerprint, save_library

    est = Estimator(a.checkpoint)
    model = model_fingerprint(a.checkpoint)
    if is_scan_folder(a.images):
        objects = a.objects.split(",") if a.objects else None
        views = read_scan_views(a.images, a.step_deg, a.camera, objects)
        lib = build_scan_library(est, views, model, str(a.images), a.step_deg or 0.0)
        cams = sorted(set(lib.camera) - {""})
        print(
            f"wrote {a.out}: scan library, {len(lib.names)} objects, {len(lib)} views "
            f"({a.step_deg or 'every'} degrees{', cameras ' + ','.join(cams) if cams else ''}), R={lib.R}"
        )
    else:
        lib = library_from_folder(est, a.images, a.pose, model)
        print(f"wrote {a.out}: pose library, {len(lib.names)} objects, R={lib.R}")
    save_library(lib, a.out)


def _library_evaluate(a):
    import json

    from ..atomic import atomic_file, check_writable
    from ..bench.library import evaluate_library, print_results, robot_queries
    from ..data.scans import read_scan_views
    from ..errors import CirclatError
    from ..library import load_library

    if a.json:
        check_writable(a.json)  # before the evaluation, not after it
    lib = load_library(a.library)
    if not lib.is_scan:
        raise CirclatError(f"{a.library} is a pose library (one view per object); evaluate a scan library.")
    step = lib.step_deg or None
    objects = lib.names if a.objects is None else a.objects.split(",")
    cams = a.camera or (",".join(sorted(set(lib.camera))) if all(lib.camera) else "all")
    queries = read_scan_views(a.images, step, cams, objects, queries=True)
    plain = read_scan_views(a.images, step, cams, lib.names) if a.peers else None
    if a.perturb == "robot":
        queries = robot_queries(queries, a.seed)
    est = None
    if a.checkpoint:
        from ..estimator import Estimator
        from ..library import model_fingerprint

        load_library(a.library, model=model_fingerprint(a.checkpoint))  # the library's own model only
        est = Estimator(a.checkpoint)
    res = evaluate_library(lib, queries, plain, estimator=est)
    res.update(library=str(a.library), images=str(a.images), perturb=a.perturb, seed=a.seed)
    print_results(res)
    if a.json:
        with atomic_file(a.json, "w") as f:
            json.dump(res, f, indent=2)
        print(f"wrote {a.json}")


def register(sub) -> None:
    lb = sub.add_parser("library", help="object library for the node's library mode (section 4)")
    ls = lb.add_subparsers(dest="library_cmd", required=True)
    b = ls.add_parser(
        "build",
        help="store known objects: their turntable scans (COIL or APC layout) or one default-pose image each",
    )
    b.add_argument("--checkpoint", required=True)
    b.add_argument(
        "--images",
        required=True,
        help="a scan folder (COIL objK__i.png, or APC layout <object>/N1_0.jpg with masks/): a scan library; "
        "a pose-set folder or a folder of <object>.png images: a pose library",
    )
    b.add_argument("--step-deg", type=positive_float, default=10.0, help="scan library: the scanned poses kept")
    b.add_argument("--camera", default="all", help="scan library, APC layout: cameras N1,...,N5 or all")
    b.add_argument("--objects", help="scan library: comma-separated objects (default all)")
    b.add_argument("--pose", type=int, default=0, help="pose library from a pose set: which pose is the default")
    b.add_argument("--out", required=True, help="library file (.npz)")
    b.set_defaults(func=_library_build)
    e = ls.add_parser("evaluate", help="a scan library against the views of SRC it does not hold")
    e.add_argument("--library", required=True)
    e.add_argument("--images", required=True, help="the scan folder (the views between the library's poses)")
    e.add_argument("--camera", help="APC layout: cameras to query (default the library's)")
    e.add_argument("--objects", help="comma-separated objects to query (default the library's)")
    e.add_argument("--perturb", choices=("none", "robot"), default="none", help="robot: as the robustness bench")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument(
        "--checkpoint", help="the library's model: adds its latent as the matcher and eq. 7 from pose 0 beside"
    )
    e.add_argument("--no-peers", dest="peers", action="store_false", help="skip plain correlation")
    e.add_argument("--json", help="write the results here")
    e.set_defaults(func=_library_evaluate)
