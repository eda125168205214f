"""The package stays a valid ament_python package that colcon builds, with working entry points."""
import os
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_package_xml_and_layout():
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "ros2_circlat"
    assert root.find("export").findtext("build_type") == "ament_python"
    assert (ROOT / "resource" / "ros2_circlat").is_file()
    cfg = (ROOT / "setup.cfg").read_text()
    assert "script_dir=$base/lib/ros2_circlat" in cfg and "install_scripts=$base/lib/ros2_circlat" in cfg


def test_shipped_node_params_cover_every_parameter():
    import yaml

    params = yaml.safe_load((ROOT / "config" / "circlat_node.yaml").read_text())["circlat_node"]["ros__parameters"]
    src = (ROOT / "ros2_circlat" / "node.py").read_text()
    import re

    declared = set(re.findall(r'^\s+d\("(\w+)"', src, re.M))
    assert declared == set(params)


@pytest.mark.skipif(shutil.which("colcon") is None and not (Path(sys.prefix) / "bin" / "colcon").exists(),
                    reason="colcon not installed")
def test_colcon_build_installs_runnable_executables(tmp_path):
    colcon = shutil.which("colcon") or str(Path(sys.prefix) / "bin" / "colcon")
    src = tmp_path / "ws" / "src" / "ros2_circlat"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".venv", "venv", "runs", "build", "install",
                                                             "log", "__pycache__", "*.egg-info"))
    r = subprocess.run([colcon, "build"], cwd=tmp_path / "ws", capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    inst = tmp_path / "ws" / "install" / "ros2_circlat"
    exe = inst / "lib" / "ros2_circlat" / "circlat_node"
    assert exe.is_file() and (inst / "share" / "ros2_circlat" / "config" / "circlat_node.yaml").is_file()
    env = dict(os.environ, PYTHONPATH=str(inst / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"))
    r = subprocess.run([sys.executable, str(exe), "--ros-args", "-p", "model_path:=/nonexistent/m.pt"],
                       capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 2 and "/nonexistent/m.pt" in r.stderr and "Traceback" not in r.stderr
