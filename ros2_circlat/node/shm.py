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


"""Fast DDS's shared-memory files in ``/dev/shm``: which are stale, removing those, and how full it is.

Each Fast DDS participant that uses shared memory (the shipped profile does) keeps a segment
``fastrtps_<id>`` and port files ``fastrtps_port<N>``, each with a lock file ``<name>_el`` that its
process holds (``flock``) while it lives. A process killed before it closes leaves them behind; a
robot that restarts a crashed node, or a test suite that kills nodes, fills ``/dev/shm`` with them.
A file is stale where nobody holds its lock, or where its lock file is gone (a port whose last
listener closed leaves the port and its mutex behind): :func:`clean_stale` removes those (as
``fastdds shm clean`` does where the Fast DDS tools are installed), never a file of a live process.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import time
from pathlib import Path

SHM = Path("/dev/shm")
MIN_AGE_S = 10.0  # a file younger than this may belong to a participant still starting: left alone
LOW_FREE = 0.1  # the start-up warning: under this share of /dev/shm free


def _held(lock: Path) -> bool:
    """Whether a live process holds ``lock`` (an ``_el`` file): a non-blocking exclusive flock fails."""
    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return True  # cannot tell (another user's file): leave it
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def stale_files(root: Path = SHM, min_age_s: float = MIN_AGE_S) -> list[Path]:
    """The Fast DDS files under ``root`` whose lock no process holds: each stale ``fastrtps_*_el`` lock
    with its segment or port file, its ``_sl`` and its ``sem.*_mutex``."""
    if not root.is_dir():
        return []
    now = time.time()
    out: list[Path] = []

    def old(p: Path) -> bool:
        try:
            return now - p.stat().st_mtime >= min_age_s
        except OSError:
            return False

    for lock in sorted(root.glob("fastrtps_*_el")):
        try:
            if not old(lock) or _held(lock):
                continue
        except OSError:
            continue
        base = lock.name[: -len("_el")]
        for name in (base, lock.name, base + "_sl", f"sem.{base}_mutex"):
            if (root / name).exists():
                out.append(root / name)
    # a segment or port whose lock file is gone (its last listener closed it, or a cleaner took it):
    # nobody can hold it any more
    for seg in sorted(root.glob("fastrtps_*")):
        if seg.name.endswith(("_el", "_sl")) or (root / (seg.name + "_el")).exists() or not old(seg):
            continue
        out += [p for p in (seg, root / f"sem.{seg.name}_mutex") if p.exists()]
    return out


def clean_stale(root: Path = SHM, min_age_s: float = MIN_AGE_S) -> tuple[int, int]:
    """Remove :func:`stale_files`: (files removed, bytes freed)."""
    n = freed = 0
    for p in stale_files(root, min_age_s):
        try:
            size = p.stat().st_size
            p.unlink()
        except OSError:
            continue
        n, freed = n + 1, freed + size
    return n, freed


def low_space_warning(root: Path = SHM) -> str | None:
    """A line for the node's start-up where ``/dev/shm`` is nearly full (None otherwise)."""
    if not root.is_dir():
        return None
    usage = shutil.disk_usage(root)
    if usage.total and usage.free / usage.total < LOW_FREE:
        stale = stale_files(root)
        return (
            f"{root} is {100 * (1 - usage.free / usage.total):.0f} % full ({usage.free / 2**20:.0f} MiB free; "
            f"{len(stale)} stale Fast DDS files): shared-memory transport may fail; `circlat dds-clean` "
            "removes the stale ones"
        )
    return None
