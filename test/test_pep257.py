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

"""ament_pep257 as `ros2 pkg create` generates it, with the project's docstring departures.

The project writes docstrings as flowing sentences with the summary on the opening line and no
blank line after it, in the descriptive mood (numpy style "Returns ..." / a noun phrase), with code
names spelled as in the code (``PoseStamped``, ``argparse``). Hence, on top of the ament convention:
D205, D209, D213, D400 and D415 (layout), D401 (mood) and D403 (code names as first words).
"""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DEPARTURES = ["D205", "D209", "D213", "D400", "D401", "D403", "D415"]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    main = pytest.importorskip("ament_pep257.main").main
    rc = main(
        argv=[
            "--add-ignore",
            *DEPARTURES,
            "--",
            str(ROOT / "ros2_circlat"),
            str(ROOT / "test"),
            str(ROOT / "launch"),
            str(ROOT / "setup.py"),
        ]
    )
    assert rc == 0, "Found code style errors / warnings"
