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

"""ruff (lint and format, ruff.toml) and mypy (setup.cfg [mypy]) on the whole package: the habits
that keep the layout readable. Both are test dependencies (setup.py extras "test")."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ["ros2_circlat", "test", "launch", "scripts", "experiments", "setup.py"]


def _tool(name: str) -> list[str]:
    exe = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if exe is None:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{name} is not installed: CI installs the test extras (pip install -e '.[test]')")
        pytest.skip(f"{name} is not installed (pip install -e '.[test]')")
    return [exe]


@pytest.mark.linter
def test_ruff_lint_and_format():
    lint = subprocess.run(_tool("ruff") + ["check", *CHECKED], cwd=ROOT, capture_output=True, text=True)
    assert lint.returncode == 0, lint.stdout[-3000:]
    fmt = subprocess.run(_tool("ruff") + ["format", "--check", *CHECKED], cwd=ROOT, capture_output=True, text=True)
    assert fmt.returncode == 0, fmt.stdout[-3000:]


@pytest.mark.linter
def test_mypy():
    run = subprocess.run(
        _tool("mypy") + ["--config-file", "setup.cfg", "--cache-dir", "/tmp/ros2_circlat_mypy"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert run.returncode == 0, run.stdout[-3000:]


def test_each_probe_says_how_it_runs_and_is_cited():
    """experiments/: each probe's docstring runs it from its own path, and docs/experiments.md cites it."""
    history = (ROOT / "docs" / "experiments.md").read_text()
    for probe in sorted((ROOT / "experiments").glob("*.py")):
        text = probe.read_text()
        assert f"python3 experiments/{probe.name}" in text, f"{probe.name}: no usage line from its own path"
        assert f"experiments/{probe.name}" in history, f"{probe.name}: not cited in docs/experiments.md"
