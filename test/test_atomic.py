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

"""Atomic writes (:mod:`ros2_circlat.atomic`): what they leave has ordinary permissions."""


def test_atomic_writes_get_ordinary_permissions(tmp_path):
    import os

    from ros2_circlat.atomic import atomic_dir, atomic_file

    old = os.umask(0o022)
    try:
        with atomic_file(tmp_path / "f.bin") as f:
            f.write(b"x")
        with atomic_dir(tmp_path / "d") as d:
            (d / "a").write_text("a")
    finally:
        os.umask(old)
    assert (tmp_path / "f.bin").stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755
