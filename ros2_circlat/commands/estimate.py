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


"""``circlat estimate``: what the node publishes for image files, without ROS.

One pair (``REF CUR``, optional ``--ref-mask``/``--cur-mask``, ``--ref-depth``/``--cur-depth``) or a CSV of
pairs (``--pairs``: columns ``ref``, ``cur`` and optionally ``ref_mask``, ``cur_mask`` (mono8, 0 =
background), ``ref_depth``, ``cur_depth`` (16-bit PNG in millimetres or 32-bit float TIFF in metres),
``ref_instances``, ``cur_instances`` (8- or 16-bit labels, 0 = background), ``ref_roi``, ``cur_roi``
("x y w h"), ``truth`` (the true yaw in radians, as published: scored on stderr); paths relative to the
CSV), run through :class:`~..pipeline.PairPipeline` as the node runs
them. ``--set NAME=VALUE``: the node's parameters, checked as the node checks them; ``crop=auto`` (the
default here) takes the input each row provides. ``--json OUT``: one record a row, in row order.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import CirclatError

if TYPE_CHECKING:
    from ..pipeline import Settings, ViewInput

BATCH = 64  # pairs a batch: one encoder call each
SIDES = ("ref", "cur")


def register(sub) -> None:
    p = sub.add_parser(
        "estimate",
        help="the node's answer for image files, without ROS (one pair, or --pairs PAIRS.csv)",
        description=__doc__.split("\n\n", 1)[1],
    )
    p.add_argument("reference", nargs="?", help="the reference view (an image file)")
    p.add_argument("current", nargs="?", help="the current view")
    for side in SIDES:
        p.add_argument(f"--{side}-mask", help=f"the {side} view's mask (mono8, 0 = background)")
        p.add_argument(f"--{side}-depth", help=f"the {side} view's aligned depth (16-bit PNG mm, float TIFF m)")
        p.add_argument(f"--{side}-instances", help=f"the {side} view's instance labels (0 = background)")
        p.add_argument(f"--{side}-roi", help=f'the {side} view\'s box, "x y w h"')
    p.add_argument("--pairs", help="a CSV of pairs with a header (ref, cur, ...); paths relative to it")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a node parameter (crop, accuracy, confidence_threshold, second_opinion, model_path, ...); crop=auto "
        "(the default) takes what each row provides",
    )
    p.add_argument("--json", help="write the records here (a list, one a row, in row order); '-' = stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main)


def settings_from(assignments: list[str]) -> Settings:
    """``--set`` values over the node's defaults -> :class:`~..pipeline.Settings` (crop auto unless set),
    checked and resolved as the node's configure does (:func:`~..params.resolve`)."""
    from ..params import PARAMS, parse_value, resolve
    from ..pipeline import Settings

    p = {prm.name: prm.default for prm in PARAMS}
    p["crop"] = "auto"
    for kv in assignments:
        name, sep, value = kv.partition("=")
        if not sep:
            raise CirclatError(f"--set {kv!r}: write NAME=VALUE, e.g. crop=depth.")
        name = name.strip()
        if name == "crop" and value == "auto":
            p["crop"] = "auto"
            continue
        p[name] = parse_value(name, value)
    crop = p["crop"]
    p = resolve({**p, "crop": "none" if crop == "auto" else crop}, None)
    p["crop"] = crop
    if p["mode"] != "pair":
        raise CirclatError(f"mode={p['mode']!r}: circlat estimate answers pairs (mode pair).")
    return Settings.from_params(p)


def read_image(path: str | Path, kind: str = "image") -> np.ndarray:
    """An image file as the node decodes its messages: colour as RGB, a mask or instance labels as
    they are (8 or 16 bit, one channel), depth in metres (float32, NaN where there is no return)."""
    import cv2

    if not Path(path).is_file():
        raise CirclatError(f"{path}: no such file.")
    flags = cv2.IMREAD_COLOR if kind == "image" else cv2.IMREAD_UNCHANGED
    img = cv2.imread(str(path), flags)
    if img is None:
        raise CirclatError(f"{path} is not an image file OpenCV can read.")
    if kind == "image":
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if img.ndim == 3:
        img = img[:, :, 0]
    if kind == "depth":
        if img.dtype == np.uint16:
            d = img.astype(np.float32) / 1000.0
        elif img.dtype in (np.float32, np.float64):
            d = img.astype(np.float32)
        else:
            raise CirclatError(f"{path}: depth is {img.dtype}; give a 16-bit PNG (mm) or a 32-bit float TIFF (m).")
        d[~np.isfinite(d) | (d <= 0)] = np.nan
        return d
    if kind == "mask":
        return np.where(img > 0, 255, 0).astype(np.uint8)
    return img


def parse_roi(text: str) -> tuple[int, int, int, int]:
    parts = text.replace(",", " ").split()
    if len(parts) != 4:
        raise CirclatError(f'roi {text!r}: give "x y w h".')
    try:
        x, y, w, h = (int(round(float(v))) for v in parts)
    except ValueError:
        raise CirclatError(f'roi {text!r}: give "x y w h" as numbers.') from None
    return x, y, w, h


def view_input(row: dict, side: str, base: Path) -> ViewInput:
    """One side of a row (a dict of the CSV's columns) -> :class:`~..pipeline.ViewInput`."""
    from ..pipeline import ViewInput

    def path(col: str) -> Path | None:
        v = (row.get(col) or "").strip()
        return None if not v else (base / v if not Path(v).is_absolute() else Path(v))

    img_path = path(side)
    if img_path is None:
        raise CirclatError(f"no {side} image.")
    v = ViewInput(read_image(img_path))
    for kind, attr in (("mask", "mask"), ("depth", "depth"), ("instances", "instances")):
        p = path(f"{side}_{kind}")
        if p is not None:
            arr = read_image(p, kind)
            if arr.shape[:2] != v.image.shape[:2]:
                raise CirclatError(
                    f"{p} is {arr.shape[1]}x{arr.shape[0]}, the image {v.image.shape[1]}x{v.image.shape[0]}."
                )
            setattr(v, attr, arr)
    roi = (row.get(f"{side}_roi") or "").strip()
    if roi:
        v.roi = parse_roi(roi)
    return v


def rows_of(args) -> tuple[list[dict], Path]:
    """The pairs asked for: the CSV's rows, or the one pair of the positional arguments."""
    if args.pairs:
        csv_path = Path(args.pairs)
        if not csv_path.is_file():
            raise CirclatError(f"--pairs {csv_path}: no such file.")
        with open(csv_path, newline="") as f:
            reader = csv.DictReader(f)
            if not reader.fieldnames or not {"ref", "cur"} <= {c.strip() for c in reader.fieldnames}:
                raise CirclatError(f"{csv_path}: the header needs the columns ref and cur (got {reader.fieldnames}).")
            rows = [{k.strip(): v for k, v in r.items() if k is not None} for r in reader]
        if args.reference or args.current:
            raise CirclatError("give REF CUR or --pairs, not both.")
        return rows, csv_path.parent
    if not (args.reference and args.current):
        raise CirclatError("give REF CUR (two image files) or --pairs PAIRS.csv.")
    row = {"ref": args.reference, "cur": args.current}
    for side in SIDES:
        for kind in ("mask", "depth", "instances", "roi"):
            v = getattr(args, f"{side}_{kind}")
            if v:
                row[f"{side}_{kind}"] = v
    return [row], Path.cwd()


def estimate_rows(pipe, rows: list[dict], base: Path, progress: bool = False) -> list[dict]:
    """Each row through the pipeline (batches of :data:`BATCH`) -> its JSON record; a row that cannot
    be read is a record with ``error`` naming it, the other rows still answered."""
    from tqdm import tqdm

    from ..pipeline import failed

    records: list[dict] = []
    bar = tqdm(total=len(rows), desc="pairs", unit="pair", disable=not progress, file=sys.stderr)
    for start in range(0, len(rows), BATCH):
        chunk, read, bad = rows[start : start + BATCH], [], {}
        for i, row in enumerate(chunk):
            try:
                read.append((i, view_input(row, "ref", base), view_input(row, "cur", base)))
            except CirclatError as e:
                bad[i] = failed(str(e), pipe.settings.crop, "read_errors")
        got = pipe.run([(r, c) for _, r, c in read])
        answers = {**bad, **{i: a for (i, _, _), a in zip(read, got)}}
        for i in range(len(chunk)):
            rec = answers[i].record()
            rec["row"] = start + i + 1
            truth = (chunk[i].get("truth") or "").strip()
            if truth:
                rec["truth"] = float(truth)
            records.append(rec)
        bar.update(len(chunk))
    bar.close()
    return records


def table(records: list[dict]) -> str:
    lines = ["| row | yaw deg | grasp deg | confidence | ambiguous | path | crop |", "|---|---|---|---|---|---|---|"]

    def deg(v):
        return "withheld" if v is None else f"{math.degrees(v):.2f}"

    for r in records:
        if "error" in r and r["confidence"] in (None, 0.0) and r["yaw"] is None:
            lines.append(f"| {r['row']} | error: {r['error']} | | | | | {r['crop']} |")
            continue
        conf = "" if r["confidence"] is None else f"{r['confidence']:.3f}"
        lines.append(
            f"| {r['row']} | {deg(r['yaw'])} | {deg(r['grasp'])} | {conf} | {'yes' if r['ambiguous'] else 'no'} | "
            f"{r['path']} | {r['crop']} |"
        )
    return "\n".join(lines) + "\n"


def summary(records: list[dict], seconds: float, load_s: float) -> str:
    """The run in one line: pairs/s (model loading apart) and, where rows give ``truth``, the scores of
    the published angles (E_pi, E_2pi, median error) and how many were withheld."""
    from ..metrics import angle_error_summary

    n = len(records)
    rate = n / max(seconds, 1e-9)
    line = f"circlat estimate: {n} pairs in {seconds:.2f} s, {rate:.0f} pairs/s (model loaded in {load_s:.2f} s)"
    scored = [r for r in records if "truth" in r]
    if scored:
        shown = [r for r in scored if r["yaw"] is not None]
        if shown:
            e = angle_error_summary([r["truth"] for r in shown], [r["yaw"] for r in shown])
            line += (
                f"; of {len(scored)} with truth, {len(shown)} published: E_pi {e['E_pi']:.4f}, "
                f"E_2pi {e['E_2pi']:.4f}, median {e['median_deg']:.2f} deg"
            )
        else:
            line += f"; of {len(scored)} with truth, none published"
    return line


def main(args) -> int:
    import time

    from ..atomic import atomic_file
    from ..pipeline import PairPipeline

    settings = settings_from(args.set)
    rows, base = rows_of(args)
    t0 = time.perf_counter()
    pipe = PairPipeline(settings)
    t1 = time.perf_counter()
    try:
        records = estimate_rows(pipe, rows, base, progress=not args.quiet and len(rows) > BATCH)
    finally:
        pipe.close()
    print(summary(records, time.perf_counter() - t1, t1 - t0), file=sys.stderr)
    for r in records:
        if "error" in r:
            print(f"circlat estimate: row {r['row']}: {r['error']}", file=sys.stderr)
    if args.json == "-":
        json.dump(records, sys.stdout, indent=1)
        sys.stdout.write("\n")
    elif args.json:
        with atomic_file(args.json, "w") as f:
            json.dump(records, f, indent=1)
        print(f"wrote {len(records)} records to {args.json}", file=sys.stderr)
    if args.json != "-":
        sys.stdout.write(table(records))
    return 0 if any(r["yaw"] is not None or "error" not in r for r in records) else 1
