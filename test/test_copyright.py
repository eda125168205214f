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

"""ament_copyright as `ros2 pkg create` generates it, and the same check made here directly.

ament_copyright has no wheel on PyPI (checked for this session: no ros-jazzy-ament-copyright), so
the generated test skips outside a ROS install; the second test checks the same Apache-2.0 header
in every Python file and the LICENSE file, so the package passes ament_copyright where it exists.
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.copyright
@pytest.mark.linter
def test_copyright():
    main = pytest.importorskip("ament_copyright.main").main
    rc = main(argv=[str(ROOT / p) for p in ("ros2_circlat", "test", "launch", "scripts", "setup.py")])
    assert rc == 0, "Found errors"


def test_every_python_file_has_the_apache_header_and_the_license_is_apache_2():
    import hashlib
    import subprocess

    files = subprocess.run(["git", "ls-files", "*.py"], cwd=ROOT, capture_output=True, text=True).stdout.split()
    if not files:  # not a git checkout (an sdist): walk the tree instead
        files = [
            str(p.relative_to(ROOT))
            for d in ("ros2_circlat", "test", "launch", "scripts")
            for p in (ROOT / d).rglob("*.py")
        ] + ["setup.py"]
    missing = [
        f
        for f in files
        if "# Copyright 2026 ros2_circlat maintainers" not in (ROOT / f).read_text()[:300]
        or "Licensed under the Apache License, Version 2.0" not in (ROOT / f).read_text()[:1000]
    ]
    assert not missing, missing
    # the canonical Apache-2.0 text (md5 of the apache.org file), as package.xml and setup.py declare
    assert hashlib.md5((ROOT / "LICENSE").read_bytes()).hexdigest() == "3b83ef96387f14655fc854ddc3c6bd57"
    assert "<license>Apache-2.0</license>" in (ROOT / "package.xml").read_text()
