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

"""``circlat data``: build datasets (COIL-proc, APC-proc, synthetic scans, procedural shapes).

The handlers parse arguments and call typed library functions, imported only when the command
runs (so ``circlat data ...`` never imports rclpy)."""

from __future__ import annotations

from ..errors import CirclatError
from .argtypes import fraction, nonnegative_int, positive_int, rgb_triple


def _data_procedural(a):
    from ..data.procedural import make_procedural

    ps = make_procedural(a.objects, a.poses, a.size, 1 if a.grey else 3, a.seed, a.folds)
    ps.save(a.dst, overwrite=a.overwrite)
    print(f"wrote {a.dst}: {len(ps.objects)} objects x {ps.n_poses} poses, {ps.size} px, {len(ps.folds)} folds")


def _data_coil(a):
    from ..data.coil import build_coil_proc, build_coil_turntable

    if a.turntable:
        ps = build_coil_turntable(a.src, a.size, a.grey, a.seed, a.folds)
    else:
        objects = a.objects if a.objects in (None, "all") else a.objects.split(",")
        ps = build_coil_proc(a.src, a.naming, a.canonical, objects, a.size, 72, a.folds, a.seed, a.grey)
    ps.save(a.dst, overwrite=a.overwrite)
    print(
        f"wrote {a.dst}: {len(ps.objects)} objects x {ps.n_poses} poses, {ps.size} px, "
        f"{len(ps.folds)} folds, naming {ps.meta['naming']}"
    )


def _data_apc(a):
    from ..data.apc import build_apc_proc, write_apc_proc

    bg = tuple(int(v) for v in a.background.split(","))
    if len(bg) != 3:
        raise CirclatError(f"--background {a.background!r}: give R,G,B such as 0,0,0.")
    report: dict = {}
    sets = build_apc_proc(
        a.src, a.camera, a.size, a.margin, bg, a.poses, a.skip_missing, a.mask_polarity, a.n_test, a.seed, report=report
    )
    write_apc_proc(sets, a.dst, overwrite=a.overwrite)
    for cam, ps in sets.items():
        print(f"N{cam}: {len(ps.objects)} objects x {ps.n_poses} poses, test objects {ps.folds[0]}")
    if report["skipped"]:
        print(f"skipped {len(report['skipped'])} object/camera scan(s) with missing or unreadable files:")
        for s in report["skipped"]:
            print(f"  {s['camera']} {s['object']}: {s['reason']}")
    print(f"wrote {a.dst}")


def _data_synth(a):
    from ..data.synth import render_scans

    render_scans(
        a.dst,
        a.objects,
        a.cameras,
        a.poses,
        a.width,
        a.height,
        a.seed,
        a.workers,
        a.overwrite,
        revolution=a.revolution,
        labelled=a.labelled,
    )
    print(f"wrote {a.dst}")


def _data_scenes(a):
    from ..data.scenes import render_scenes

    w, sep, h = a.size.partition("x")
    if not (sep and w.isdigit() and h.isdigit()):
        raise CirclatError(f"--size {a.size!r}: give WIDTHxHEIGHT, such as 160x160.")
    fams = tuple(f.strip() for f in a.families.split(",")) if a.families else None
    render_scenes(
        a.dst,
        a.scenes,
        int(w),
        int(h),
        a.seed,
        a.distractors,
        **({"families": fams} if fams else {}),
        split=a.split,
        workers=a.workers,
        overwrite=a.overwrite,
    )
    print(f"wrote {a.dst}")


def register(sub) -> None:
    d = sub.add_parser("data", help="build datasets (COIL-proc, APC-proc, synthetic scans)")
    ds = d.add_subparsers(dest="data_cmd", required=True)

    p = ds.add_parser("procedural", help="rotated textured shapes (tests, smoke runs)")
    p.add_argument("dst")
    p.add_argument("--objects", type=positive_int, default=12)
    p.add_argument("--poses", type=positive_int, default=36)
    p.add_argument("--size", type=positive_int, default=32)
    p.add_argument("--folds", type=positive_int, default=4)
    p.add_argument("--grey", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(func=_data_procedural)

    c = ds.add_parser("coil-proc", help="COIL-proc (section 5.1) from COIL-100 or COIL-20 images")
    c.add_argument("src", help="folder of objK__A.png images")
    c.add_argument("dst")
    c.add_argument(
        "--naming",
        default="auto",
        choices=["auto", "angle", "index"],
        help="angle: COIL-100 (A in degrees); index: COIL-20 processed (A = pose index)",
    )
    c.add_argument(
        "--canonical",
        help="YAML map object -> canonical angle in degrees (default: the paper's "
        "24-object map for COIL-100, first pose otherwise)",
    )
    c.add_argument("--objects", help="comma list of objects, or 'all' (default: the map's objects, else all)")
    c.add_argument("--size", type=positive_int, default=128)
    c.add_argument("--folds", type=positive_int, default=4)
    c.add_argument("--grey", action="store_true", help="store one grey channel")
    c.add_argument("--turntable", action="store_true", help="keep COIL's own 72 turntable views instead")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--overwrite", action="store_true")
    c.set_defaults(func=_data_coil)

    a = ds.add_parser("apc-proc", help="APC-proc (section 5.2) from APC/BigBIRD-layout scans")
    a.add_argument("src")
    a.add_argument("dst")
    a.add_argument("--camera", default="all", help="N1..N5, a list N1,N5, or all")
    a.add_argument("--size", type=positive_int, default=128)
    a.add_argument("--margin", type=fraction, default=0.05, help="crop margin, share of the crop side")
    a.add_argument("--background", type=rgb_triple, default="0,0,0", help="R,G,B of erased pixels")
    a.add_argument(
        "--mask-polarity", default="auto", choices=["auto", "black", "white"], help="which mask colour is the object"
    )
    a.add_argument("--poses", type=positive_int, help="turntable poses (default: SRC/synth.yaml's, else 120 as in APC)")
    a.add_argument("--skip-missing", action="store_true", help="drop objects with missing files, and report them")
    a.add_argument("--n-test", type=int, help="test objects per camera (default 7 of 27, scaled)")
    a.add_argument("--seed", type=int, default=0)
    a.add_argument("--overwrite", action="store_true")
    a.set_defaults(func=_data_apc)

    s = ds.add_parser("synth-scans", help="render APC-layout turntable scans with pybullet")
    s.add_argument("dst")
    s.add_argument("--objects", type=nonnegative_int, default=10, help="objects from pybullet_data's meshes")
    s.add_argument(
        "--revolution",
        type=nonnegative_int,
        default=0,
        help="bodies of revolution (rev_NNN) after them: upright, centred, plain; every pose the same view",
    )
    s.add_argument(
        "--labelled",
        type=nonnegative_int,
        default=0,
        help="labelled bodies of revolution (lab_NNN) after those: only a label on one side tells the pose",
    )
    s.add_argument("--cameras", default="1-5")
    s.add_argument("--poses", type=int, default=120)
    s.add_argument("--width", type=int, default=320)
    s.add_argument("--height", type=int, default=256)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--workers", type=int)
    s.add_argument("--overwrite", action="store_true")
    s.set_defaults(func=_data_synth)

    sc = ds.add_parser(
        "scenes", help="pybullet table-top and bin scenes in pairs (the target turned): RGB, depth, instance masks"
    )
    sc.add_argument("dst")
    sc.add_argument("--scenes", type=positive_int, default=100, help="scene pairs")
    sc.add_argument("--size", default="160x160", help="WIDTHxHEIGHT of each view")
    sc.add_argument(
        "--distractors", type=nonnegative_int, default=3, help="at most this many objects beside the target"
    )
    sc.add_argument("--families", help="table texture families, comma list of procedural,structured,pybullet,photo")
    sc.add_argument(
        "--split",
        default="all",
        choices=("all", "train", "val", "test"),
        help="the meshes' object split (random_urdfs NNN %% 5: 3 val, 4 test, the rest train)",
    )
    sc.add_argument("--seed", type=int, default=0)
    sc.add_argument("--workers", type=positive_int, help="processes (default: every core)")
    sc.add_argument("--overwrite", action="store_true")
    sc.set_defaults(func=_data_scenes)
