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

"""Table-top and bin scenes rendered with pybullet on the CPU: RGB, depth and instance masks, in pairs.

Each scene is a textured table (sometimes a bin on it), one target object from ``pybullet_data``'s
meshes near the middle and 0-``max_distractors`` other meshes beside it (40-70 % of its size), lit
at random and seen from above by a pinhole camera of random tilt and field of view that frames the
target (its footprint spans 30-60 % of the frame's height, the whole object in view). A scene
is rendered twice, views ``a`` and ``b``: between them the target turns on the table by a random
continuous angle about the vertical, the camera moves a little and the light changes; the
distractors stay where they are. The truth ``yaw`` is the turn from ``a`` to ``b``, counter-clockwise
as seen from the camera (positive = counter-clockwise on the display, the project's image sign).

The table's texture comes from one of four families (``procedural`` gratings and blobs,
``structured`` bricks, cells and grain, ``pybullet`` pybullet_data's own textures, ``photo``
skimage's training photographs); ``scenes.yaml`` records each scene's family so that a benchmark can
hold a whole family out. Layout: ``OUT/scenes.yaml`` and per scene ``OUT/NNNNN/{a,b}_rgb.png``,
``{a,b}_depth.png`` (16-bit, millimetres along the optical axis, 0 = no return),
``{a,b}_instances.png`` (0 table and bin, 1 the target, 2.. the distractors). Seeded and
deterministic; on every core; needs the ``[synth]`` extra.
"""

from __future__ import annotations

import math
import os
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import torch
import yaml
from tqdm import tqdm

from ..atomic import atomic_dir
from ..errors import CirclatError
from .synth import TEXTURES, _pybullet, mesh_catalogue

FAMILIES = ("procedural", "structured", "pybullet", "photo")
SPLITS = ("all", "train", "val", "test")


def split_catalogue(catalogue: list[str], split: str) -> list[str]:
    """The meshes of one object split: ``random_urdfs/NNN`` with NNN % 5 == 3 are ``val``, == 4 ``test``,
    the rest (and the textured meshes) ``train``; ``all`` is the whole catalogue."""
    if split not in SPLITS:
        raise CirclatError(f"--split {split!r}; use one of {', '.join(SPLITS)}.")
    if split == "all":
        return list(catalogue)

    def part(urdf: str) -> str:
        head = urdf.split("/")
        if head[0] != "random_urdfs" or not head[1].isdigit():
            return "train"
        return {3: "val", 4: "test"}.get(int(head[1]) % 5, "train")

    return [u for u in catalogue if part(u) == split]


NEAR, FAR = 0.05, 3.0  # the renderer's clip planes, metres
FRAMING = (0.3, 0.6)  # the target's footprint diameter as a share of the frame's height (drawn per scene)
MIN_CLEARANCE = 0.06  # metres between the camera and the target's top, at the least


def linear_depth(buffer: np.ndarray, near: float = NEAR, far: float = FAR) -> np.ndarray:
    """pybullet's (OpenGL) depth buffer in [0, 1] -> metres along the optical axis."""
    d = np.asarray(buffer, np.float64)
    return (far * near / (far - (far - near) * d)).astype(np.float32)


def intrinsics(width: int, height: int, fov_deg: float) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) of the renderer's camera: ``fov_deg`` is the vertical field of view."""
    f = (height / 2) / math.tan(math.radians(fov_deg) / 2)
    return f, f, (width - 1) / 2, (height - 1) / 2


def _texture_file(family: str, rng: np.random.Generator, tmp: Path, data_path: str) -> str:
    """A PNG for the table from ``family``: a file of pybullet_data, or one written into ``tmp``."""
    if family == "pybullet":
        return str(Path(data_path) / TEXTURES[int(rng.integers(len(TEXTURES)))])
    from .textures import TRAIN_TEXTURES, _load, procedural_textures, structured_textures

    seed = int(rng.integers(2**31))
    if family == "procedural":
        img = procedural_textures(1, 256, seed)[0]
    elif family == "structured":
        img = structured_textures(1, 256, seed)[0]
    elif family == "photo":
        img = _load(TRAIN_TEXTURES[int(rng.integers(len(TRAIN_TEXTURES)))], 256)
    else:
        raise CirclatError(f"texture family {family!r}; use one of {', '.join(FAMILIES)}.")
    path = tmp / f"tex_{seed}.png"
    cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    return str(path)


class _Renderer:
    """One pybullet client, reused for many scenes (a worker's share)."""

    def __init__(self, split: str = "all"):
        self.p, pd = _pybullet()
        self.data_path = pd.getDataPath()
        self.cid = self.p.connect(self.p.DIRECT)
        self.p.setAdditionalSearchPath(self.data_path, physicsClientId=self.cid)
        self.catalogue = split_catalogue(mesh_catalogue(), split)
        self.extent: dict[str, np.ndarray] = {}  # urdf -> its AABB size at scale 1
        self.tmp = Path(tempfile.mkdtemp(prefix="circlat_scenes_"))

    def close(self):
        import shutil

        self.p.disconnect(self.cid)
        shutil.rmtree(self.tmp, ignore_errors=True)

    def _box(self, half, pos, rgba, texture=None):
        p, c = self.p, self.cid
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=c)
        body = p.createMultiBody(0, -1, vis, basePosition=pos, physicsClientId=c)
        if texture is not None:
            if texture not in self.textures:
                self.textures[texture] = p.loadTexture(texture, physicsClientId=c)
            p.changeVisualShape(body, -1, textureUniqueId=self.textures[texture], physicsClientId=c)
        return body

    def _mesh(self, urdf: str, size: float, rgba, lying: bool):
        """A mesh whose largest extent is ``size`` metres, resting on z=0 at the origin, in colour ``rgba``
        (over its own texture where it has one: random_urdfs' meshes have no texture coordinates, so a
        texture on them renders as speckle) -> (body, its orientation, its base centre, its xy radius)."""
        p, c = self.p, self.cid
        if urdf not in self.extent:
            b = p.loadURDF(urdf, physicsClientId=c)
            lo, hi = p.getAABB(b, physicsClientId=c)
            self.extent[urdf] = np.maximum(np.subtract(hi, lo), 1e-6)
            p.removeBody(b, physicsClientId=c)
        scale = size / float(self.extent[urdf].max())
        body = p.loadURDF(urdf, globalScaling=scale, physicsClientId=c)
        for j in range(-1, p.getNumJoints(body, physicsClientId=c)):
            p.changeVisualShape(body, j, rgbaColor=list(rgba), physicsClientId=c)
        tilt = p.getQuaternionFromEuler([math.pi / 2 if lying else 0.0, 0, 0])
        p.resetBasePositionAndOrientation(body, [0, 0, 0], tilt, physicsClientId=c)
        lo, hi = p.getAABB(body, physicsClientId=c)
        centre = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        radius = 0.5 * math.hypot(hi[0] - lo[0], hi[1] - lo[1])
        return body, tilt, centre, radius

    def _top(self, body) -> float:
        """How tall the body stands (its highest point above its lowest, metres: resting on the table)."""
        lo, hi = self.p.getAABB(body, physicsClientId=self.cid)
        return float(hi[2] - lo[2])

    def _place(self, body, tilt, centre, xy, yaw):
        """Turn the mesh by ``yaw`` about the vertical through its own centre, that centre on ``xy``."""
        p, c = self.p, self.cid
        rot = p.getQuaternionFromEuler([0, 0, yaw])
        q = p.multiplyTransforms([0, 0, 0], rot, [0, 0, 0], tilt)[1]
        local = p.multiplyTransforms([0, 0, 0], rot, [-centre[0], -centre[1], 0], [0, 0, 0, 1])[0]
        p.resetBasePositionAndOrientation(body, [xy[0] + local[0], xy[1] + local[1], -centre[2]], q, physicsClientId=c)

    def scene(self, index: int, seed: int, width: int, height: int, max_distractors: int, families, out: Path):
        p, c = self.p, self.cid
        rng = np.random.default_rng([seed, index])
        p.resetSimulation(physicsClientId=c)
        self.textures: dict[str, int] = {}  # loaded textures die with the simulation
        family = families[int(rng.integers(len(families)))]
        tex = _texture_file(family, rng, self.tmp, self.data_path)
        tile = float(rng.uniform(0.12, 0.35))  # the texture repeats every tile, as on a real table top
        k = int(math.ceil(0.6 / tile))
        for ix in range(-k, k):
            for iy in range(-k, k):
                self._box([tile / 2, tile / 2, 0.01], [(ix + 0.5) * tile, (iy + 0.5) * tile, -0.01], [1, 1, 1, 1], tex)
        bin_half = None
        if rng.random() < 0.3:  # a bin on the table around the target
            bin_half = float(rng.uniform(0.15, 0.22))
            wall_h = float(rng.uniform(0.03, 0.08))
            col = [*rng.uniform(0.1, 0.9, 3), 1]
            for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                half = [0.006, bin_half, wall_h / 2] if sx else [bin_half, 0.006, wall_h / 2]
                self._box(half, [sx * bin_half, sy * bin_half, wall_h / 2], col)
        cat = self.catalogue
        n_tex = len([u for u in cat if not u.startswith("random_urdfs")])

        def pick():
            if n_tex and (rng.random() < 0.15 or n_tex == len(cat)):
                return cat[int(rng.integers(n_tex))]
            return cat[n_tex + int(rng.integers(len(cat) - n_tex))]

        def colour():
            return tuple(float(v) for v in (*rng.uniform(0.1, 1.0, 3), 1.0))

        size = float(rng.uniform(0.07, 0.15))
        t_urdf = pick()
        target = self._mesh(t_urdf, size, colour(), bool(rng.random() < 0.2))
        t_xy = rng.uniform(-0.02, 0.02, 2)
        bodies = [target[0]]
        placed = [(t_xy, target[3])]
        distractors = []
        for _ in range(int(rng.integers(0, max_distractors + 1))):
            d_size = size * float(rng.uniform(0.4, 0.7))
            d_urdf = pick()
            d = self._mesh(d_urdf, d_size, colour(), bool(rng.random() < 0.3))
            for _try in range(20):  # beside the target, touching nothing (a depth blob of its own)
                ang = rng.uniform(0, 2 * math.pi)
                r = target[3] + d[3] + rng.uniform(0.01, 0.05)
                xy = t_xy + r * np.array([math.cos(ang), math.sin(ang)])
                inside = bin_half is None or np.all(np.abs(xy) + d[3] < bin_half - 0.01)
                if inside and all(np.linalg.norm(xy - q) > d[3] + rq + 0.01 for q, rq in placed):
                    break
            else:
                p.removeBody(d[0], physicsClientId=c)
                continue
            self._place(d[0], d[1], d[2], xy, rng.uniform(0, 2 * math.pi))
            placed.append((xy, d[3]))
            bodies.append(d[0])
            distractors.append(d_urdf)
        yaw0 = float(rng.uniform(0, 2 * math.pi))
        turn = float(rng.uniform(-math.pi, math.pi))
        fov = float(rng.uniform(40, 60))
        # the camera frames the target, as a robot's does the object it is about to grasp: its footprint
        # (the circle about its turning axis, whatever the turn) spans FRAMING of the frame's height at
        # its top, so that the whole object is in view whatever it is (a flat disc, a tall stick)
        half_view = math.tan(math.radians(fov) / 2)
        share = float(rng.uniform(*FRAMING))
        top = self._top(target[0])
        cam_h = top + max(MIN_CLEARANCE, target[3] / (share * half_view))
        tilt = math.radians(float(rng.uniform(0, 8)))
        tilt_dir = float(rng.uniform(0, 2 * math.pi))
        roll = float(rng.uniform(0, 2 * math.pi))  # the camera's up vector on the table
        views = {}
        for v, yaw in (("a", yaw0), ("b", yaw0 + turn)):
            self._place(target[0], target[1], target[2], t_xy, yaw)
            h = cam_h * float(rng.uniform(0.95, 1.05))
            jitter = 0.1 * (cam_h - top) * half_view  # a tenth of the half frame at the target's top
            look = np.array([*(t_xy + rng.uniform(-jitter, jitter, 2)), 0.0])
            off = h * math.tan(tilt) * np.array([math.cos(tilt_dir), math.sin(tilt_dir), 0.0])
            eye = look + off + np.array([0, 0, h])
            up = [math.cos(roll), math.sin(roll), 0.0]
            view = p.computeViewMatrix(eye.tolist(), look.tolist(), up, physicsClientId=c)
            proj = p.computeProjectionMatrixFOV(fov, width / height, NEAR, FAR, physicsClientId=c)
            ld = rng.normal(size=3)
            ld[2] = abs(ld[2]) + 1.0
            _, _, rgba, depth, seg = p.getCameraImage(
                width,
                height,
                view,
                proj,
                renderer=p.ER_TINY_RENDERER,
                lightDirection=ld.tolist(),
                lightAmbientCoeff=float(rng.uniform(0.3, 0.7)),
                lightDiffuseCoeff=float(rng.uniform(0.4, 0.9)),
                lightSpecularCoeff=float(rng.uniform(0.0, 0.4)),
                shadow=int(rng.random() < 0.5),
                physicsClientId=c,
            )
            rgb = np.asarray(rgba, np.uint8).reshape(height, width, 4)[:, :, :3]
            seg = np.asarray(seg).reshape(height, width)
            inst = np.zeros((height, width), np.uint8)
            for k, b in enumerate(bodies):
                inst[seg == b] = k + 1
            z = linear_depth(np.asarray(depth).reshape(height, width))
            mm = np.where(seg >= 0, np.clip(np.round(z * 1000), 0, 65535), 0).astype(np.uint16)
            cv2.imwrite(str(out / f"{v}_rgb.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
            cv2.imwrite(str(out / f"{v}_depth.png"), mm)
            cv2.imwrite(str(out / f"{v}_instances.png"), inst)
            views[v] = {"camera_height_m": round(h, 4), "target_px": int((inst == 1).sum())}
        fx, fy, cx, cy = intrinsics(width, height, fov)
        return {
            "scene": f"{index:05d}",
            "yaw": round(turn, 6),
            "family": family,
            "texture": Path(tex).name if family == "pybullet" else family,
            "bin": bin_half is not None,
            "target": t_urdf,
            "target_size_m": round(size, 4),
            "distractors": distractors,
            "fov_deg": round(fov, 3),
            "tilt_deg": round(math.degrees(tilt), 3),
            "intrinsics": [round(fx, 3), round(fy, 3), cx, cy],
            "views": views,
        }


def _render_chunk(args) -> list[dict]:
    indices, seed, width, height, max_distractors, families, split, root = args
    r = _Renderer(split)
    try:
        rows = []
        for i in indices:
            d = Path(root) / f"{i:05d}"
            d.mkdir(parents=True, exist_ok=True)
            rows.append(r.scene(i, seed, width, height, max_distractors, families, d))
        return rows
    finally:
        r.close()


def render_scenes(
    dst,
    n_scenes: int = 100,
    width: int = 160,
    height: int = 160,
    seed: int = 0,
    max_distractors: int = 3,
    families=FAMILIES,
    split: str = "all",
    workers: int | None = None,
    overwrite: bool = False,
    progress: bool = True,
) -> Path:
    """Render ``n_scenes`` scene pairs into dst/ (atomic: dst appears only when complete), the table
    textures drawn from ``families``, the meshes from the object ``split`` (:func:`split_catalogue`)."""
    families = tuple(families)
    bad = [f for f in families if f not in FAMILIES]
    if bad or not families:
        raise CirclatError(f"--families {','.join(families)}: use some of {', '.join(FAMILIES)}.")
    split_catalogue([], split)  # an unknown split: its one-line error before any work
    if n_scenes < 1 or max_distractors < 0:
        raise CirclatError(f"--scenes {n_scenes} --distractors {max_distractors}: at least 1 and 0.")
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        raise CirclatError(f"--size {width}x{height}: each side 16 to 4096 pixels.")
    workers = max(1, min(workers or os.cpu_count() or 1, n_scenes))
    chunk = max(1, min(25, math.ceil(n_scenes / workers)))
    with atomic_dir(dst, overwrite=overwrite) as tmp:
        jobs = [
            (list(range(s, min(n_scenes, s + chunk))), seed, width, height, max_distractors, families, split, str(tmp))
            for s in range(0, n_scenes, chunk)
        ]
        rows: list[dict] = []
        bar = tqdm(total=n_scenes, desc="scenes", unit="scene", disable=not progress)
        if workers > 1:
            with ProcessPoolExecutor(workers) as ex:
                for got in ex.map(_render_chunk, jobs):
                    rows += got
                    bar.update(len(got))
        else:
            for j in jobs:
                got = _render_chunk(j)
                rows += got
                bar.update(len(got))
        bar.close()
        meta = {
            "generator": "ros2_circlat data scenes",
            "seed": seed,
            "image_size": [width, height],
            "depth": "16-bit PNG, millimetres along the optical axis, 0 = no return",
            "yaw": "radians, the target's turn from view a to view b, counter-clockwise on the display",
            "families": list(families),
            "split": split,
            "scenes": rows,
        }
        (tmp / "scenes.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return Path(dst)


def load_scenes(src) -> dict:
    """``scenes.yaml`` of a folder :func:`render_scenes` wrote (CirclatError if there is none)."""
    f = Path(src) / "scenes.yaml"
    if not f.is_file():
        raise CirclatError(f"{src}: no scenes.yaml here; make one with `circlat data scenes {src} --scenes N`.")
    return yaml.safe_load(f.read_text())


def read_view(src, scene: str, view: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One view of a scene -> (RGB uint8, depth metres float32 with NaN for no return, instances uint8)."""
    d = Path(src) / scene

    def read(name: str, flags: int) -> np.ndarray:
        img = cv2.imread(str(d / name), flags)
        if img is None:
            raise CirclatError(f"{d / name}: missing or unreadable; render the scenes again.")
        return np.asarray(img)

    rgb = cv2.cvtColor(read(f"{view}_rgb.png", cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    mm = read(f"{view}_depth.png", cv2.IMREAD_UNCHANGED).astype(np.float32)
    depth = np.where(mm > 0, mm / 1000.0, np.nan).astype(np.float32)
    return rgb, depth, read(f"{view}_instances.png", cv2.IMREAD_UNCHANGED)


class SceneViews:
    """Rendered scene views as training batches of the mask head (``train_only: mask``, the
    ``rendered_scenes`` section of a training config): the whole frame and the target's mask.

    Every view of ``src`` (a :func:`render_scenes` folder) is loaded once at twice the model size
    (the frame's centred square, as the estimator fits it); each sample turns it about the frame's
    centre by any angle (``turn``), offsets it by +-``p.offset`` / 2 of the frame and scales it by
    1 +- ``p.scale`` / 2 (the frame's outside mirrored in), relights it with ``p``'s light and sensor
    (:func:`.perturb.photometric`) and area-averages it to the model size, as
    :class:`.perturb.RandomisedPairs` renders its views. :meth:`sample` has RandomisedPairs' interface;
    the pairs are two unrelated views with shift 0, so they serve the mask loss only."""

    def __init__(self, src, size: int, channels: int, p, seed: int = 0, turn: bool = True, progress: bool = True):
        from ..preprocess import centre_square, resize_square, with_channels

        meta = load_scenes(src)
        self.size, self.p, self.turn = size, p, turn
        self.gen = torch.Generator().manual_seed(seed)
        imgs, masks = [], []
        for s in tqdm(meta["scenes"], desc="scene views", unit="scene", disable=not progress):
            for v in "ab":
                rgb, _depth, inst = read_view(src, s["scene"], v)
                rgb, inst = centre_square(rgb), centre_square(inst)
                imgs.append(resize_square(with_channels(rgb, channels), 2 * size))
                masks.append(resize_square(np.where(inst == 1, 255, 0).astype(np.uint8)[:, :, None], 2 * size))
        if not imgs:
            raise CirclatError(f"{src}: no scene views to train on.")
        self.images = torch.from_numpy(np.stack(imgs)).permute(0, 3, 1, 2).contiguous()
        self.masks = torch.from_numpy(np.stack(masks)).permute(0, 3, 1, 2).contiguous()

    def __len__(self) -> int:
        return len(self.images)

    def views(self, b: int, j: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """-> b perturbed frames (b, c, size, size) in [0, 1] and their target masks (b, 1, size, size):
        the stored views ``j`` (``b`` at random if None; scene k's views a and b are 2k and 2k + 1)."""
        from .perturb import as_float, photometric, warp

        g = self.gen
        if j is None:
            j = torch.randint(len(self.images), (b,), generator=g)
        rot = torch.rand(b, generator=g) * 2 * math.pi * self.turn
        off = (torch.rand(b, 2, generator=g) * 2 - 1) * self.p.offset
        sc = 1 + (torch.rand(b, generator=g) * 2 - 1) * self.p.scale / 2
        c = self.images.shape[1]
        both = warp(
            torch.cat([as_float(self.images[j]), as_float(self.masks[j])], 1), rot, off, sc, 2 * self.size, "reflection"
        )
        img, m = photometric(both[:, :c], self.p, g), both[:, c:].clamp(0, 1)
        pool = lambda v: torch.nn.functional.avg_pool2d(v, 2)  # noqa: E731
        return pool(img), pool(m)

    def sample(self, b: int) -> tuple:
        """RandomisedPairs' tuple: (x, y), r = 0, masks (m_x, m_y), clean = (x, y)."""
        x, mx = self.views(b)
        y, my = self.views(b)
        return x, y, torch.zeros(b, dtype=torch.long), (mx, my), (x, y)
