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


def test_every_camera_elevation_has_a_shipped_model_within_the_size_budget():
    from ros2_circlat.checkpoint import read_checkpoint
    from ros2_circlat.data.synth import ELEVATIONS_DEG
    from ros2_circlat.resources import CAMERA_MODELS, DEFAULT_MODEL, model_for_elevation

    assert sorted(CAMERA_MODELS) == list(ELEVATIONS_DEG) and CAMERA_MODELS[89.0] == DEFAULT_MODEL
    models = ROOT / "models"
    for elevation, name in CAMERA_MODELS.items():
        assert (models / name).stat().st_size <= 20 * 2**20, name
        ck = read_checkpoint(models / name)
        card = models / name.replace(".pt", ".md")  # each has its own short card, listed in the index
        assert card.is_file() and len(card.read_text()) <= 8000, card
        assert f"`{name}`" in card.read_text() and f"`{name}`" in (models / "README.md").read_text()
        if elevation < 89.0:  # side and oblique views: trained on that camera's renders, named in the file
            assert ck["meta"]["label"].startswith(f"N{ELEVATIONS_DEG.index(elevation) + 1}-side"), name
    for f in models.glob("*.pt"):  # the models no camera picks (circlat_tabletop.pt) too
        card = f.with_suffix(".md")
        assert f.stat().st_size <= 20 * 2**20 and card.is_file() and len(card.read_text()) <= 8000, f
        assert f"`{f.name}`" in card.read_text() and f"`{f.name}`" in (models / "README.md").read_text(), f
    assert sum(f.stat().st_size for f in models.glob("*.pt")) <= 25 * 2**20
    # the nearest elevation; a tie goes to the steeper camera
    assert [model_for_elevation(e)[0] for e in (0.0, 19.9, 20.0, 45.0, 60.0, 79.0, 80.0, 90.0)] == [
        10.0,
        10.0,
        30.0,
        50.0,
        70.0,
        70.0,
        89.0,
        89.0,
    ]
    assert model_for_elevation(50.0)[1].endswith("models/circlat_n3.pt")
    with pytest.raises(ValueError):
        model_for_elevation(-1.0)


def test_shipped_node_params_and_readme_follow_the_parameter_table():
    import yaml

    from ros2_circlat.params import PARAMS, yaml_defaults

    params = yaml.safe_load((ROOT / "config" / "circlat_node.yaml").read_text())["/**"]["ros__parameters"]
    assert params == yaml_defaults()  # same names, same defaults, same types
    from ros2_circlat.params import markdown_table

    page = (ROOT / "docs" / "parameters.md").read_text()
    missing = [p.name for p in PARAMS if f"`{p.name}`" not in page]
    assert not missing, f"docs/parameters.md does not list {missing}"
    assert markdown_table() in page  # the page's table is the node's table, verbatim (scripts/params_doc.py)
    assert "docs/parameters.md" in (ROOT / "README.md").read_text()


# runs a module as `python -m` does, and says on stderr how many ROS contexts it initialised (a DDS
# participant needs one) and whether it imported torch
_CONTEXT_PROBE = """
import runpy, sys
import rclpy.context
inits = []
real_init = rclpy.context.Context.init
def counted(self, *a, **k):
    inits.append(1)
    return real_init(self, *a, **k)
rclpy.context.Context.init = counted
try:
    sys.argv = sys.argv[1:]
    runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
finally:
    print(f"PROBE contexts={len(inits)} torch={'torch' in sys.modules}", file=sys.stderr)
"""


@pytest.mark.parametrize("cmd", [["-m", "ros2_circlat.cli", "node", "--help"], ["-m", "ros2_circlat.node", "-h"]])
def test_node_help_prints_every_parameter_and_starts_no_node(cmd):
    pytest.importorskip("rclpy")
    import time

    from ros2_circlat.params import PARAMS

    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", _CONTEXT_PROBE, *cmd[1:]], capture_output=True, text=True, timeout=30)
    dt = time.monotonic() - t0
    assert proc.returncode == 0, proc.stderr
    assert dt < 10.0 and "PROBE contexts=0 torch=False" in proc.stderr, proc.stderr  # no DDS participant, no torch
    for p in PARAMS:
        assert f"  {p.name} (" in proc.stdout
    assert "--ros-args" in proc.stdout and "[runtime]" in proc.stdout and "loaded" not in proc.stdout + proc.stderr


def test_node_unknown_argument_is_one_line_error():
    proc = subprocess.run(
        [sys.executable, "-m", "ros2_circlat.node", "--bogus"], capture_output=True, text=True, timeout=30
    )
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "circlat_node: error: unknown arguments '--bogus'" in proc.stderr and "--ros-args" in proc.stderr


@pytest.mark.skipif(
    shutil.which("colcon") is None and not (Path(sys.prefix) / "bin" / "colcon").exists(), reason="colcon not installed"
)
def test_colcon_build_installs_runnable_executables(tmp_path):
    colcon = shutil.which("colcon") or str(Path(sys.prefix) / "bin" / "colcon")
    src = tmp_path / "ws" / "src" / "ros2_circlat"
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(
            ".git", ".venv", "venv", "runs", "build", "install", "log", "__pycache__", "*.egg-info"
        ),
    )
    r = subprocess.run([colcon, "build"], cwd=tmp_path / "ws", capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    inst = tmp_path / "ws" / "install" / "ros2_circlat"
    exe = inst / "lib" / "ros2_circlat" / "circlat_node"
    assert exe.is_file() and (inst / "share" / "ros2_circlat" / "config" / "circlat_node.yaml").is_file()
    assert (inst / "share" / "ros2_circlat" / "launch" / "circlat.launch.py").is_file()
    assert (inst / "share" / "ros2_circlat" / "config" / "fastdds_large_images.xml").is_file()
    site = inst / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" / "site-packages"
    env = dict(os.environ, PYTHONPATH=str(site))
    r = subprocess.run(
        [sys.executable, str(exe), "--ros-args", "-p", "model_path:=/nonexistent/m.pt"],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert r.returncode == 2 and "/nonexistent/m.pt" in r.stderr and "Traceback" not in r.stderr


def launch_module():
    """launch/circlat.launch.py as a module, its `launch`/`launch_ros` imports stubbed (neither is on
    PyPI): its tables and its pure helpers are what is checked."""
    import importlib.util
    import sys
    import types

    stubs = {}
    for name in ("launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions",
                 "ament_index_python", "ament_index_python.packages"):  # fmt: skip
        if name not in sys.modules:
            mod = types.ModuleType(name)
            for attr in ("DeclareLaunchArgument", "OpaqueFunction", "SetEnvironmentVariable", "EnvironmentVariable",
                         "LaunchConfiguration", "LifecycleNode", "get_package_share_directory",
                         "LaunchDescription"):  # fmt: skip
                setattr(mod, attr, object)
            stubs[name] = mod
    saved = {k: sys.modules.get(k) for k in stubs}
    sys.modules.update(stubs)
    try:
        spec = importlib.util.spec_from_file_location("circlat_launch", ROOT / "launch" / "circlat.launch.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v
    return module


def test_launch_file_parses_and_its_arguments_are_node_parameters():
    """`launch`/`launch_ros` are not on PyPI: the file is checked as far as this machine allows
    (it parses, declares generate_launch_description, and each node-parameter argument exists)."""
    import ast

    from ros2_circlat.params import BY_NAME

    src = (ROOT / "launch" / "circlat.launch.py").read_text()
    tree = ast.parse(src)
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description" for n in tree.body)
    m = launch_module()
    args, node_params = m.ARGUMENTS, m.NODE_PARAMETERS
    assert {
        "namespace",
        "node_name",
        "params_file",
        "use_sim_time",
        "model_path",
        "image_transport",
        "autostart",
    } <= set(args)
    assert "LifecycleNode(" in src  # lifecycle events and `ros2 lifecycle` work on what it starts
    for name in node_params:
        assert name in args and args[name][0] == m.UNSET, name  # left out: the parameters file's value
        if name != "use_sim_time":  # rclpy's own parameter
            assert name in BY_NAME, name
    assert 'glob("launch/*.launch.py")' in (ROOT / "setup.py").read_text()
    # the DDS profile: set for what the launch starts, under the variables the package reads
    from ros2_circlat.resources import DDS_PROFILE_VARIABLES

    assert m.DDS_PROFILE_VARIABLES == DDS_PROFILE_VARIABLES and "dds_profile" in args
    assert 'SetEnvironmentVariable(v, LaunchConfiguration("dds_profile"))' in src


def test_the_dds_profile_is_what_fast_dds_loads_without_an_error(tmp_path):
    """config/fastdds_large_images.xml: a shared-memory segment that holds whole 1280x720 rgb8 frames
    (the publisher's, so a frame is never fragmented over UDP) and UDP kept for other hosts, in the
    default participant profile; a process under it starts its ROS participant with no XML error
    (a broken profile prints Fast DDS's XMLPARSER errors: the control), and `circlat dds-profile`
    names the file."""
    from ros2_circlat.resources import dds_profile_path

    path = dds_profile_path()
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(path).getroot()
    kinds = {t.findtext("f:transport_id", "", ns): t for t in root.iterfind(".//f:transport_descriptor", ns)}
    shm = [t for t in kinds.values() if t.findtext("f:type", "", ns) == "SHM"]
    assert len(shm) == 1 and int(shm[0].findtext("f:segment_size", "0", ns)) >= 4 * 1280 * 720 * 3
    part = root.find(".//f:participant", ns)
    assert part is not None and part.get("is_default_profile") == "true"
    used = [kinds[t.text].findtext("f:type", "", ns) for t in part.iterfind(".//f:userTransports/f:transport_id", ns)]
    assert sorted(used) == ["SHM", "UDPv4"] and part.findtext(".//f:useBuiltinTransports", "", ns) == "false"

    def start(profile):
        probe = "import rclpy; rclpy.init(); n = rclpy.create_node('dds_profile_probe'); print('up'); rclpy.shutdown()"
        env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(profile), RMW_IMPLEMENTATION="rmw_fastrtps_cpp")
        r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, env=env)
        return r.returncode, r.stdout + r.stderr

    rc, out = start(path)
    # the profile's own errors (XML, transports); a port whose lock file a killed process left in /dev/shm
    # ("open_and_lock_file failed") is the machine's debris, not the profile's (test_shm)
    errors = [ln for ln in out.splitlines() if "Error" in ln and "open_and_lock_file" not in ln]
    assert rc == 0 and "up" in out and not errors, out
    bad = tmp_path / "bad.xml"
    bad.write_text(
        Path(path)
        .read_text()
        .replace(
            "<transport_id>circlat_udp</transport_id>\n        </user",
            "<transport_id>nope</transport_id>\n        </user",
        )
    )  # a transport it does not define
    assert "nope" in bad.read_text() and "XMLPARSER" in start(bad)[1]
    r = subprocess.run(
        [sys.executable, "-m", "ros2_circlat.cli", "dds-profile"], capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0 and Path(r.stdout.strip()).samefile(path)


def test_package_xml_declares_every_ros_package_the_code_imports():
    """rosdep installs what package.xml names: every ROS package imported by the package and the launch
    file is an exec_depend, every one the tests import a test_depend or exec_depend."""
    import ast

    root = ET.parse(ROOT / "package.xml").getroot()
    execs = {e.text for e in root.findall("exec_depend")}
    tests = execs | {e.text for e in root.findall("test_depend")}

    def ros_imports(folder):
        names = set()
        for f in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text())):
                mods = [a.name for a in node.names] if isinstance(node, ast.Import) else []
                if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    mods = [node.module]
                for m in mods:
                    top = m.split(".")[0]
                    if top in ("rclpy", "launch", "launch_ros", "ament_index_python") or top.endswith(
                        ("_msgs", "_srvs")
                    ):
                        names.add(top)
                    if top == "rcl_interfaces" or top == "builtin_interfaces":
                        names.add(top)
        return names

    shipped = ros_imports("ros2_circlat") | ros_imports("launch")
    assert {"rclpy", "launch", "launch_ros", "sensor_msgs"} <= shipped  # the scan sees them
    assert not shipped - execs, f"package.xml lacks exec_depend {sorted(shipped - execs)}"
    missing = ros_imports("test") - tests
    assert not missing, f"package.xml lacks test_depend {sorted(missing)}"


def test_a_shipped_models_bare_name_reads_the_shipped_file(tmp_path, monkeypatch):
    """``model_path:=circlat_tabletop.pt`` (and ``--checkpoint``) from any working folder: a bare name
    that is no file there reads the shipped model; any other missing name is still one clear error."""
    import pytest
    import torch

    from ros2_circlat.checkpoint import read_checkpoint
    from ros2_circlat.errors import CirclatError

    want = read_checkpoint(ROOT / "models" / "circlat_tabletop.pt")["state_dict"]
    monkeypatch.chdir(tmp_path)
    got = read_checkpoint("circlat_tabletop.pt")["state_dict"]
    assert got.keys() == want.keys() and all(torch.equal(got[k], want[k]) for k in want)
    with pytest.raises(CirclatError, match="checkpoint no_such_model.pt does not exist"):
        read_checkpoint("no_such_model.pt")


def test_the_launch_file_keeps_the_parameters_files_values_where_no_argument_is_given(tmp_path):
    """A parameters file that sets each node-parameter argument's parameter: the node's parameter list
    (the file, then the given overrides, later entries winning as in launch_ros) keeps every file value
    where the launch line gives nothing, and takes the launch line's, typed, where it does."""
    import yaml

    m = launch_module()
    mine = {
        "use_sim_time": True,
        "model_path": "/models/mine.pt",
        "camera_elevation_deg": 30.0,
        "reference_topic": "/cam_a/image",
        "current_topic": "/cam_b/image",
        "image_transport": "compressed",
        "autostart": False,
    }
    assert set(mine) == set(m.NODE_PARAMETERS)
    path = tmp_path / "mine.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": mine}}))

    def node_values(given: dict) -> dict:
        values = {name: given.get(name, m.UNSET) for name in m.NODE_PARAMETERS}
        layers = [yaml.safe_load(path.read_text())["/**"]["ros__parameters"], m.given_overrides(values)]
        out: dict = {}
        for layer in layers:
            out.update(layer)
        return out

    assert node_values({}) == mine
    got = node_values({"model_path": "/other.pt", "autostart": "true", "camera_elevation_deg": "50"})
    assert got == {**mine, "model_path": "/other.pt", "autostart": True, "camera_elevation_deg": 50.0}
    assert node_values({"model_path": ""})["model_path"] == ""  # '' (the shipped default) is a value given
