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

"""Atomic writes: everything is written under a temporary name and renamed when complete.

An interrupted run therefore never leaves a half-written checkpoint, dataset or bag under the
final name. Temporaries are hidden siblings named ``.NAME.<pid>-<random>.tmp``: a run killed
with SIGKILL cannot remove its own, so the next write to the same destination removes every
temporary of NAME whose process is gone (:func:`remove_stale`). Errors name the destination,
never the temporary.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import CirclatError


def _umask_mode(base: int) -> int:
    """``base`` (0o666 files, 0o777 folders) less the process umask, as open()/mkdir() would give."""
    mask = os.umask(0)
    os.umask(mask)
    return base & ~mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


_TEMPORARY = re.compile(r"^\.(.+)\.(\d+)-[^./]*\.tmp$")  # what _prefix and mkstemp/mkdtemp name


def remove_stale(path: str | os.PathLike) -> list[Path]:
    """Remove the temporaries left by killed runs (their pid no longer exists) next to ``path``: of
    any destination in its folder, not only its own (a killed ``bag make bags/a`` leaves hundreds of
    MB that the next write anywhere in ``bags/`` takes away)."""
    path = Path(path)
    removed: list[Path] = []
    if not path.parent.is_dir():
        return removed
    for tmp in path.parent.glob(".*.tmp"):
        m = _TEMPORARY.match(tmp.name)
        if m and int(m.group(2)) != os.getpid() and not _pid_alive(int(m.group(2))):
            if tmp.is_dir():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)
            removed.append(tmp)
    old = path.with_name(f".{path.name}.old")  # an overwrite killed between its two renames
    if old.exists() and path.exists():
        shutil.rmtree(old, ignore_errors=True)
        removed.append(old)
    return removed


def _prefix(path: Path) -> str:
    return f".{path.name}.{os.getpid()}-"


def _named(e: OSError, path: Path, tmp) -> BaseException:
    """An OSError about the temporary, told about the destination the user named."""
    from .errors import CirclatError

    if str(tmp) in str(e.filename or "") or str(tmp) in str(e):
        return CirclatError(f"writing {path} failed: {e.strerror or e}")
    return e


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike, mode: str = "wb") -> Iterator:
    """Open a temporary file next to ``path``; rename it onto ``path`` only on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(path)
    fd, tmp = tempfile.mkstemp(prefix=_prefix(path), suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _umask_mode(0o666))  # mkstemp makes 0600; a shipped file must be readable like any other
        os.replace(tmp, path)
    except OSError as e:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise _named(e, path, tmp) from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike, overwrite: bool = False) -> Iterator[Path]:
    """Yield a temporary directory next to ``path``; rename it onto ``path`` on success.

    With ``overwrite`` an existing ``path`` is replaced only after the new one is complete.
    """
    from .errors import CirclatError

    path = Path(path)
    if path.exists() and not overwrite:
        raise CirclatError(f"{path} already exists; remove it or pass --overwrite.")
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(path)
    tmp = Path(tempfile.mkdtemp(prefix=_prefix(path), suffix=".tmp", dir=path.parent))
    try:
        os.chmod(tmp, _umask_mode(0o777))
        yield tmp
        if path.exists():
            old = path.with_name(f".{path.name}.old")
            shutil.rmtree(old, ignore_errors=True)
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise _named(e, path, tmp) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def check_writable(path: str | os.PathLike) -> None:
    """Refuse, before any work, an output path that :func:`atomic_file` could not write: a folder, or
    a parent that is not a writable folder."""
    path = Path(path)
    if path.is_dir():
        raise CirclatError(f"output {path} is a folder; name a file in it.")
    parent = path.parent
    while not parent.exists():  # atomic_file creates missing folders: the first existing one counts
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise CirclatError(f"output {path}: {parent} is not a folder this process may write in.")
