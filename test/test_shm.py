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

"""Fast DDS's files in /dev/shm: a killed participant's are found stale and removed, a live one's are
kept (its lock held), on real Fast DDS processes; and the files in a folder built by hand."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros2_circlat.node.shm import SHM, clean_stale, low_space_warning, stale_files

PARTICIPANT = (
    "import rclpy, sys, time\n"
    "rclpy.init(); n = rclpy.create_node('shm_probe')\n"
    "print('up', flush=True)\n"
    "time.sleep(120)\n"
)


def start_participant():
    env = dict(os.environ, RMW_IMPLEMENTATION="rmw_fastrtps_cpp")
    before = set(os.listdir(SHM))
    proc = subprocess.Popen([sys.executable, "-c", PARTICIPANT], stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "up"
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:  # its lock files appear once the participant is built
        mine = {f for f in set(os.listdir(SHM)) - before if f.endswith("_el")}
        if mine:
            return proc, mine
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the participant made no Fast DDS lock file in /dev/shm within 20 s")


@pytest.mark.skipif(not SHM.is_dir(), reason="no /dev/shm")
def test_a_killed_participants_files_are_stale_and_a_live_ones_are_not():
    pytest.importorskip("rclpy")
    live, live_locks = start_participant()
    dead, dead_locks = start_participant()
    try:
        dead.send_signal(signal.SIGKILL)  # no chance to close: its files stay behind
        dead.wait(timeout=30)
        stale = {p.name for p in stale_files(min_age_s=0.0)}
        assert dead_locks <= stale, (dead_locks, stale)
        assert not (live_locks & stale), live_locks & stale
        clean_stale(min_age_s=0.0)
        left = set(os.listdir(SHM))
        assert not (dead_locks & left) and live_locks <= left
        assert not {f[: -len("_el")] for f in dead_locks} & left  # the segments and ports went with their locks
    finally:
        live.kill()
        live.wait(timeout=30)
        clean_stale(min_age_s=0.0)


def test_stale_files_by_hand(tmp_path):
    """A lock nobody holds: its segment, port, _sl and mutex files are stale; a young file is left alone."""
    import fcntl

    for name in ("fastrtps_abc", "fastrtps_abc_el", "fastrtps_port7001", "fastrtps_port7001_el",
                 "fastrtps_port7001_sl", "sem.fastrtps_port7001_mutex", "fastrtps_held", "fastrtps_held_el",
                 "unrelated"):  # fmt: skip
        (tmp_path / name).write_bytes(b"x" * 10)
    old = time.time() - 60
    for p in tmp_path.iterdir():
        os.utime(p, (old, old))
    fd = os.open(tmp_path / "fastrtps_held_el", os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        got = {p.name for p in stale_files(tmp_path)}
        assert got == {"fastrtps_abc", "fastrtps_abc_el", "fastrtps_port7001", "fastrtps_port7001_el",
                       "fastrtps_port7001_sl", "sem.fastrtps_port7001_mutex"}  # fmt: skip
        (tmp_path / "fastrtps_young_el").write_bytes(b"")
        assert "fastrtps_young_el" not in {p.name for p in stale_files(tmp_path)}
        for name in ("fastrtps_port7002", "sem.fastrtps_port7002_mutex"):  # a closed port: its lock file gone
            (tmp_path / name).write_bytes(b"x" * 10)
            os.utime(tmp_path / name, (old, old))
        assert {"fastrtps_port7002", "sem.fastrtps_port7002_mutex"} <= {p.name for p in stale_files(tmp_path)}
        assert clean_stale(tmp_path) == (8, 80)
        kept = ["fastrtps_held", "fastrtps_held_el", "fastrtps_young_el", "unrelated"]
        assert sorted(p.name for p in tmp_path.iterdir()) == kept
    finally:
        os.close(fd)
    assert low_space_warning(Path(tmp_path) / "absent") is None
