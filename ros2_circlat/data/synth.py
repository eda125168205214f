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

"""Synthetic turntable scans in the APC / BigBIRD layout, rendered with pybullet on the CPU.

Five cameras on a quarter arc from nearly horizontal (N1) to overhead (N5) as in the paper's
Figure 4; objects from ``pybullet_data`` (``random_urdfs`` and some textured meshes) are placed
off the turntable centre like APC, with varied colours, textures and light. The output is the
exact layout ``apc-proc`` reads (JPEG images, PBM masks with the object black on white), so the
whole pipeline runs unchanged on it. Seeded and deterministic. Needs the ``[synth]`` extra.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import cv2
import numpy as np
import yaml
from tqdm import tqdm

from ..atomic import atomic_dir
from ..errors import CirclatError

ELEVATIONS_DEG = (10.0, 30.0, 50.0, 70.0, 89.0)  # N1 (front) .. N5 (overhead)
TEXTURED = (
    "duck_vhacd.urdf",
    "teddy_vhacd.urdf",
    "objects/mug.urdf",
    "lego/lego.urdf",
    "jenga/jenga.urdf",
    "cube_small.urdf",
    "block.urdf",
    "domino/domino.urdf",
)
TEXTURES = ("checker_blue.png", "cube.png", "duckCM.png", "colors16.png", "checker_grid.jpg")


def _pybullet():
    try:
        import pybullet as p
        import pybullet_data
    except ImportError:
        raise CirclatError(
            "synth-scans needs pybullet: pip install 'ros2_circlat[synth]' (or pip install pybullet)."
        ) from None
    return p, pybullet_data


@dataclass
class ObjectSpec:
    name: str
    urdf: str
    size_m: float  # largest extent after scaling
    offset: tuple  # (x, y) from the turntable centre, metres
    yaw0: float  # initial yaw on the turntable, radians
    lying: bool  # on its side instead of upright
    rgba: tuple
    texture: str | None
    light_dir: tuple
    ambient: float
    diffuse: float
    profile: tuple | None = None  # a body of revolution: ((radius, height), ...) of its lathe profile
    label: int | None = None  # a labelled body of revolution: the seed of its label (:func:`label_texture`)


def mesh_catalogue() -> list[str]:
    _, pd = _pybullet()
    root = Path(pd.getDataPath())
    rand = sorted(str(p.relative_to(root)) for p in (root / "random_urdfs").glob("*/*.urdf"))
    tex = [t for t in TEXTURED if (root / t).is_file()]
    return tex + rand


def make_specs(n_objects: int, seed: int) -> list[ObjectSpec]:
    rng = np.random.default_rng(seed)
    cat = mesh_catalogue()
    n_tex = len([c for c in cat if not c.startswith("random_urdfs")])
    picks = []
    for _ in range(n_objects):
        if rng.random() < 0.15 and n_tex:
            picks.append(cat[int(rng.integers(n_tex))])
        else:
            picks.append(cat[n_tex + int(rng.integers(len(cat) - n_tex))])
    specs = []
    for i, urdf in enumerate(picks):
        r, th = rng.uniform(0.0, 0.05), rng.uniform(0, 2 * math.pi)
        ld = rng.normal(size=3)
        ld[2] = abs(ld[2]) + 1.0
        specs.append(
            ObjectSpec(
                name=f"synth_{i:03d}",
                urdf=urdf,
                size_m=float(rng.uniform(0.09, 0.15)),
                offset=(float(r * math.cos(th)), float(r * math.sin(th))),
                yaw0=float(rng.uniform(0, 2 * math.pi)),
                lying=bool(rng.random() < 0.25),
                rgba=tuple(float(v) for v in (*rng.uniform(0.15, 1.0, 3), 1.0)),
                texture=(TEXTURES[int(rng.integers(len(TEXTURES)))] if rng.random() < 0.4 else None),
                light_dir=tuple(float(v) for v in ld),
                ambient=float(rng.uniform(0.3, 0.7)),
                diffuse=float(rng.uniform(0.4, 0.9)),
            )
        )
    return specs


PROFILES = ("cylinder", "frustum", "vase", "bottle", "bowl", "ball")


def revolution_specs(n_objects: int, seed: int, labelled: bool = False) -> list[ObjectSpec]:
    """``n_objects`` bodies of revolution about the vertical (cylinders, frusta, vases, bottles, bowls,
    balls: random lathe profiles), plain-coloured, upright and centred on the turntable, so that every
    turntable pose gives the same view: their yaw is unobservable. Trained on, they teach the
    shift-consistency loss (whose targets are then random shifts of one latent) that such a view has a
    flat latent, so that eq. 7's confidence is low on them (issue 15, item 4).

    ``labelled``: each carries a label instead (:func:`label_texture`; named ``lab_NNN``): a can, a
    bottle, a cup whose silhouette never changes, so that only the label tells its pose, the hard case
    of a scan library (COIL-20's cup, bottle and pot). Balls and bowls are left out there."""
    rng = np.random.default_rng(seed + (7919 if labelled else 0))
    kinds = PROFILES[:4] if labelled else PROFILES
    specs = []
    for i in range(n_objects):
        kind = kinds[i % len(kinds)]
        t = np.linspace(0.0, 1.0, 17)
        r0, r1 = rng.uniform(0.25, 0.6), rng.uniform(0.15, 0.6)
        if kind == "cylinder":
            r = np.full_like(t, r0)
        elif kind == "frustum":
            r = r0 + (r1 - r0) * t
        elif kind == "vase":
            r = r0 * (1 + rng.uniform(0.2, 0.5) * np.sin(np.pi * (rng.uniform(1, 2.5) * t + rng.uniform(0, 1))))
        elif kind == "bottle":
            neck = rng.uniform(0.55, 0.8)
            r = np.where(t < neck, r0, r0 * 0.35 + (r0 * 0.65) * np.clip(1 - (t - neck) / 0.15, 0, 1))
        elif kind == "bowl":
            r = r0 * 0.4 + (r0 * 0.9) * np.sqrt(t)
        else:  # ball
            r = r0 * np.sqrt(np.clip(1 - (2 * t - 1) ** 2, 0.0, 1.0)) + 1e-3
        height = rng.uniform(0.5, 2.0) if kind not in ("ball", "bowl") else (2 * r0 if kind == "ball" else r0)
        ld = rng.normal(size=3)
        ld[2] = abs(ld[2]) + 1.0
        specs.append(
            ObjectSpec(
                name=f"{'lab' if labelled else 'rev'}_{i:03d}",
                urdf=f"lathe:{kind}:{seed}:{i}",
                size_m=float(rng.uniform(0.09, 0.15)),
                offset=(0.0, 0.0),
                yaw0=0.0,
                lying=False,
                rgba=tuple(float(v) for v in (*rng.uniform(0.15, 1.0, 3), 1.0)),
                texture=None,
                light_dir=tuple(float(v) for v in ld),
                ambient=float(rng.uniform(0.3, 0.7)),
                diffuse=float(rng.uniform(0.4, 0.9)),
                profile=tuple((float(a), float(b * height)) for a, b in zip(r, t)),
                label=int(rng.integers(1 << 30)) if labelled else None,
            )
        )
    if labelled:  # a label shows on a light body
        specs = [replace(sp, rgba=tuple(float(v) for v in (*rng.uniform(0.7, 1.0, 3), 1.0))) for sp in specs]
    return specs


def label_texture(seed: int, size: int = 256) -> np.ndarray:
    """A label's texture (size x size RGB uint8; u round the body, v up it): plain white but for one
    band 15-40 % of the way round and 25-60 % of the height, holding a few darker shapes (a logo,
    lines of text) at 30-70 % contrast."""
    rng = np.random.default_rng(seed)
    tex = np.full((size, size, 3), 255, np.uint8)
    w, h = int(size * rng.uniform(0.15, 0.4)), int(size * rng.uniform(0.25, 0.6))
    x0, y0 = int(rng.integers(0, size - w)), int(rng.integers(0, size - h))
    band = rng.uniform(0.6, 1.0, 3) * 255
    tex[y0 : y0 + h, x0 : x0 + w] = band.astype(np.uint8)
    for _ in range(int(rng.integers(3, 8))):
        col = tuple(int(c) for c in band * (1 - rng.uniform(0.3, 0.7)))
        cx, cy = int(x0 + rng.uniform(0.1, 0.9) * w), int(y0 + rng.uniform(0.1, 0.9) * h)
        if rng.random() < 0.4:
            ax = (max(2, int(rng.uniform(0.1, 0.3) * w)), max(2, int(rng.uniform(0.1, 0.3) * h)))
            cv2.ellipse(tex, (cx, cy), ax, 0, 0, 360, col, -1)
        else:  # a line of text
            lw = int(rng.uniform(0.3, 0.8) * w)
            cv2.rectangle(tex, (cx - lw // 2, cy), (cx + lw // 2, cy + max(2, h // 12)), col, -1)
    return tex


def write_lathe_urdf(profile, dst_dir, segments: int = 48) -> str:
    """A closed triangle mesh (OBJ, smooth normals, texture coordinates: u round the axis, v up it) of
    the surface of revolution of ``profile`` ((radius, height), ...) about +z, capped at both ends, and
    a URDF that shows it -> the URDF's path."""
    rh = np.asarray(profile, np.float64)
    n, m = len(rh), segments + 1  # the seam's column twice (u 0 and 1)
    th = 2 * math.pi * np.arange(m) / segments
    ring = np.stack([rh[:, :1] * np.cos(th)[None], rh[:, :1] * np.sin(th)[None], np.repeat(rh[:, 1:], m, 1)], -1)
    verts = np.concatenate([ring.reshape(-1, 3), [[0, 0, rh[0, 1]], [0, 0, rh[-1, 1]]]])
    bottom, top = n * m, n * m + 1
    faces = []
    for i in range(n - 1):
        for j in range(m - 1):
            a, b, c, e = i * m + j, i * m + j + 1, (i + 1) * m + j + 1, (i + 1) * m + j
            faces += [(a, b, c), (a, c, e)]
    for j in range(m - 1):
        faces += [(bottom, j + 1, j), (top, (n - 1) * m + j, (n - 1) * m + j + 1)]
    f = np.asarray(faces)
    fn = np.cross(verts[f[:, 1]] - verts[f[:, 0]], verts[f[:, 2]] - verts[f[:, 0]])
    vn = np.zeros_like(verts)
    for k in range(3):
        np.add.at(vn, f[:, k], fn)
    d = Path(dst_dir)
    # smooth normals across the seam: its two columns share theirs
    seam = vn[: n * m].reshape(n, m, 3)
    seam[:, 0] = seam[:, -1] = seam[:, 0] + seam[:, -1]
    vn /= np.linalg.norm(vn, axis=1, keepdims=True) + 1e-12
    uv = np.stack(np.meshgrid(np.arange(m) / (m - 1), np.arange(n) / (n - 1)), -1).reshape(-1, 2)
    uv = np.concatenate([uv, [[0.5, 0.0], [0.5, 1.0]]])  # the caps' centres
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts] + [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vn]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in uv]
    lines += [f"f {a + 1}/{a + 1}/{a + 1} {b + 1}/{b + 1}/{b + 1} {c + 1}/{c + 1}/{c + 1}" for a, b, c in f]
    (d / "lathe.obj").write_text("\n".join(lines) + "\n")
    geom = f'<geometry><mesh filename="{d / "lathe.obj"}" scale="1 1 1"/></geometry>'
    inertia = '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/>'
    (d / "lathe.urdf").write_text(
        # the collision shape (its convex hull) gives the renderer the object's extent (getAABB)
        f'<?xml version="1.0"?><robot name="lathe"><link name="base">'
        f"<visual>{geom}</visual><collision>{geom}</collision>"
        f'<inertial><mass value="1"/>{inertia}</inertial></link></robot>\n'
    )
    return str(d / "lathe.urdf")


def _render_object(args) -> str:
    spec = args[0]
    if spec.profile is None:
        return _render_one(*args)
    import tempfile

    with tempfile.TemporaryDirectory(prefix="circlat_lathe_") as tmp:
        texture = spec.texture
        if spec.label is not None:
            texture = str(Path(tmp) / "label.png")
            cv2.imwrite(texture, label_texture(spec.label))
        return _render_one(replace(spec, urdf=write_lathe_urdf(spec.profile, tmp), texture=texture), *args[1:])


def _render_one(spec, out_dir, cameras, poses, width, height) -> str:
    p, pd = _pybullet()
    cid = p.connect(p.DIRECT)
    try:
        p.setAdditionalSearchPath(pd.getDataPath(), physicsClientId=cid)
        plane = p.loadURDF("plane.urdf", physicsClientId=cid)
        p.changeVisualShape(plane, -1, rgbaColor=[0.55, 0.55, 0.5, 1], physicsClientId=cid)
        body = p.loadURDF(spec.urdf, physicsClientId=cid)
        lo, hi = p.getAABB(body, physicsClientId=cid)
        extent = max(top - bottom for top, bottom in zip(hi, lo)) or 1.0
        p.removeBody(body, physicsClientId=cid)
        body = p.loadURDF(spec.urdf, globalScaling=spec.size_m / extent, physicsClientId=cid)
        p.changeVisualShape(body, -1, rgbaColor=list(spec.rgba), physicsClientId=cid)
        for j in range(p.getNumJoints(body, physicsClientId=cid)):
            p.changeVisualShape(body, j, rgbaColor=list(spec.rgba), physicsClientId=cid)
        if spec.texture:
            tex = p.loadTexture(spec.texture, physicsClientId=cid)
            p.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=cid)
        tilt = p.getQuaternionFromEuler([math.pi / 2 if spec.lying else 0.0, 0, 0])
        p.resetBasePositionAndOrientation(body, [0, 0, 0], tilt, physicsClientId=cid)
        lo, hi = p.getAABB(body, physicsClientId=cid)
        # turntable frame: the object's own centre sits at `offset`, its lowest point on z=0
        cx, cy, z0 = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, -lo[2]
        top = hi[2] - lo[2]
        proj = p.computeProjectionMatrixFOV(32, width / height, 0.02, 3.0)
        d = Path(out_dir) / spec.name
        (d / "masks").mkdir(parents=True, exist_ok=True)
        for a_i in range(poses):
            a = 2 * math.pi * a_i / poses
            ca, sa = math.cos(a), math.sin(a)
            rot = p.getQuaternionFromEuler([0, 0, spec.yaw0 + a])
            q = p.multiplyTransforms([0, 0, 0], rot, [0, 0, 0], tilt)[1]
            # place the object's own centre on the rotated offset
            local = p.multiplyTransforms([0, 0, 0], rot, [-cx, -cy, 0], [0, 0, 0, 1])[0]
            ox, oy = spec.offset
            pos = [ca * ox - sa * oy + local[0], sa * ox + ca * oy + local[1], z0]
            p.resetBasePositionAndOrientation(body, pos, q, physicsClientId=cid)
            for cam in cameras:
                view = p.computeViewMatrixFromYawPitchRoll([0, 0, top / 2], 0.62, 0.0, -ELEVATIONS_DEG[cam - 1], 0.0, 2)
                w, h, rgba, _, seg = p.getCameraImage(
                    width,
                    height,
                    view,
                    proj,
                    renderer=p.ER_TINY_RENDERER,
                    lightDirection=list(spec.light_dir),
                    lightAmbientCoeff=spec.ambient,
                    lightDiffuseCoeff=spec.diffuse,
                    lightSpecularCoeff=0.2,
                    shadow=0,
                    physicsClientId=cid,
                )
                rgb = np.asarray(rgba, np.uint8).reshape(h, w, 4)[:, :, :3]
                mask = np.asarray(seg).reshape(h, w) == body
                ang = round(a_i * 360 / poses)
                cv2.imwrite(
                    str(d / f"N{cam}_{ang}.jpg"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 92]
                )
                cv2.imwrite(str(d / "masks" / f"N{cam}_{ang}_mask.pbm"), np.where(mask, 0, 255).astype(np.uint8))
    finally:
        p.disconnect(cid)
    return spec.name


def render_scans(
    dst,
    n_objects: int = 10,
    cameras="1-5",
    poses: int = 120,
    width: int = 320,
    height: int = 256,
    seed: int = 0,
    workers: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
    revolution: int = 0,
    labelled: int = 0,
) -> Path:
    """Render ``n_objects`` turntable scans, then ``revolution`` bodies of revolution and ``labelled``
    labelled ones (:func:`revolution_specs`, named ``rev_NNN``, ``lab_NNN``), into dst/ (atomic: dst
    appears only when complete)."""
    from .apc import parse_cameras

    cams = parse_cameras(cameras)
    if poses < 2:
        raise CirclatError(f"--poses {poses}: a turntable scan needs at least 2 poses.")
    if min(n_objects, revolution, labelled) < 0 or n_objects + revolution + labelled < 1:
        raise CirclatError(
            f"--objects {n_objects} --revolution {revolution} --labelled {labelled}: "
            "each at least 0, together at least 1."
        )
    specs = make_specs(n_objects, seed) + revolution_specs(revolution, seed) + revolution_specs(labelled, seed, True)
    workers = workers or min(len(specs), os.cpu_count() or 1)
    with atomic_dir(dst, overwrite=overwrite) as tmp:
        jobs = [(s, str(tmp), cams, poses, width, height) for s in specs]
        bar = tqdm(total=len(jobs), desc="render", disable=not progress)
        if workers > 1:
            with ProcessPoolExecutor(workers) as ex:
                for _ in ex.map(_render_object, jobs):
                    bar.update(1)
        else:
            for j in jobs:
                _render_object(j)
                bar.update(1)
        bar.close()
        (tmp / "synth.yaml").write_text(
            yaml.safe_dump(
                {
                    "generator": "ros2_circlat synth-scans",
                    "seed": seed,
                    "poses": poses,
                    "cameras": [f"N{c}" for c in cams],
                    "elevations_deg": {f"N{c}": ELEVATIONS_DEG[c - 1] for c in cams},
                    "image_size": [width, height],
                    "objects": [asdict(s) for s in specs],
                },
                sort_keys=False,
            )
        )
    return Path(dst)
