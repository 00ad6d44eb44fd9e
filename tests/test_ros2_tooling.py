"""ROS 2 tooling after ``source ros2_ws/install/setup.sh``: every interface of
the workspace and every message it is built from resolve the way ros2cli
(``ros2 interface show``) resolves them.

ros2cli looks packages up in the ament index of the prefixes on
``AMENT_PREFIX_PATH``. The PyPI wheels install std_msgs, geometry_msgs,
builtin_interfaces (and their ament index) into the venv, so sourcing the
workspace must put the venv's prefix on that path too, or ``ros2 interface
show lpg_msgs/msg/ContactPlan`` stops at "Unknown package 'std_msgs'".

The check runs in a fresh ``bash`` that sources the venv and the workspace
as a user does, with none of this process's ROS variables inherited.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SOURCES = REPO / "ros2_ws" / "src"
SETUP = REPO / "ros2_ws" / "install" / "setup.sh"
ACTIVATE = REPO / ".venv" / "bin" / "activate"
PROJECT_PACKAGES = ("lpg_msgs", "tf2_msgs")
DEPENDENCIES = ("std_msgs", "geometry_msgs", "builtin_interfaces")
# What a user's fresh shell has not set; inherited, they would hide a workspace that misses the venv.
INHERITED = ("AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH", "AMENT_CURRENT_PREFIX",
             "COLCON_CURRENT_PREFIX", "PYTHONPATH", "VIRTUAL_ENV", "LD_LIBRARY_PATH",
             "_ROS_WHEELS_BOOTSTRAP_COMPLETE")

# Runs in the sourced shell: resolves the given interfaces and, recursively, every
# non-primitive field type of them, through the ament index; prints one JSON object.
RESOLVE = r"""
import json, os, sys
from ament_index_python import get_package_share_directory, get_resource, has_resource
from rosidl_adapter.parser import parse_message_string
try:
    from rosidl_runtime_py import get_interface_path
except ImportError:
    get_interface_path = None

todo, found, errors = list(json.loads(sys.argv[1])), {}, {}
while todo:
    name = todo.pop()
    if name in found or name in errors:
        continue
    package, kind, short = name.split("/")
    try:
        prefix = has_resource("packages", package)
        if not prefix:
            raise LookupError(f"Unknown package '{package}'")
        listing, index_prefix = get_resource("rosidl_interfaces", package)
        path = os.path.join(get_package_share_directory(package), kind, short + ".msg")
        with open(path) as f:
            text = f.read()
        entry = {"path": path, "prefix": prefix, "index_prefix": index_prefix, "text": text,
                 "listing": sorted(line for line in listing.splitlines() if line.endswith(".msg"))}
        if get_interface_path is not None:
            entry["interface_path"] = get_interface_path([package, kind, short + ".msg"])
        found[name] = entry
    except (LookupError, OSError) as error:
        errors[name] = f"{type(error).__name__}: {error}"
        continue
    for field in parse_message_string(package, short, text).fields:
        if not field.type.is_primitive_type():
            todo.append(f"{field.type.pkg_name}/msg/{field.type.type}")
print(json.dumps({"found": found, "errors": errors, "ament_prefix_path": os.environ.get("AMENT_PREFIX_PATH", ""),
                  "venv_prefix": sys.prefix, "runtime_py": get_interface_path is not None}))
"""


def _project_interfaces() -> dict[str, Path]:
    """``pkg/msg/Name`` -> its source ``.msg`` file, for every message of the workspace."""
    return {f"{package}/msg/{path.stem}": path for package in PROJECT_PACKAGES
            for path in sorted((SOURCES / package / "msg").glob("*.msg"))}


def _resolve_in_sourced_shell(names: list[str]) -> dict:
    """Run :data:`RESOLVE` in ``bash`` after sourcing the venv and the workspace."""
    env = {k: v for k, v in os.environ.items() if k not in INHERITED}
    command = f'source "{ACTIVATE}" && source "{SETUP}" && exec python -c "$0" "$1"'
    result = subprocess.run(["bash", "-c", command, RESOLVE, json.dumps(names)], cwd=REPO, env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def resolved() -> dict:
    if not ACTIVATE.is_file() or not SETUP.is_file():
        pytest.skip("the venv or the workspace is not built: run make setup")
    return _resolve_in_sourced_shell(sorted(_project_interfaces()))


def test_every_interface_and_dependency_resolves_after_sourcing_the_workspace(resolved):
    # "Unknown package 'std_msgs'" (and its kin) is what ros2 interface show would print
    assert resolved["errors"] == {}
    prefixes = resolved["ament_prefix_path"].split(os.pathsep)
    assert "" not in prefixes and resolved["venv_prefix"] in prefixes, prefixes
    # the workspace overlays the venv, not the other way round
    for package in PROJECT_PACKAGES:
        assert prefixes.index(str(REPO / "ros2_ws" / "install" / package)) < prefixes.index(resolved["venv_prefix"])
    packages = {name.split("/")[0] for name in resolved["found"]}
    assert set(PROJECT_PACKAGES) | set(DEPENDENCIES) <= packages
    # the closure went through the nested types (ContactPlan -> Header -> Time, Pose -> Point / Quaternion)
    for name in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time", "geometry_msgs/msg/Pose",
                 "geometry_msgs/msg/Point", "geometry_msgs/msg/Quaternion"):
        assert name in resolved["found"], name


def test_project_interfaces_resolve_to_their_sources(resolved):
    sources = _project_interfaces()
    for name, source in sources.items():
        entry = resolved["found"][name]
        assert entry["text"] == source.read_text(), name
        assert Path(entry["prefix"]) == REPO / "ros2_ws" / "install" / name.split("/")[0], name
    for package in PROJECT_PACKAGES:  # the index lists exactly the package's messages
        ours = {name for name in sources if name.startswith(package + "/")}
        listing = resolved["found"][min(ours)]["listing"]
        assert {f"{package}/{line[:-len('.msg')]}" for line in listing} == ours, package


def test_dependencies_resolve_to_the_wheels_files(resolved):
    venv = Path(resolved["venv_prefix"])
    dependencies = {name: entry for name, entry in resolved["found"].items()
                    if name.split("/")[0] not in PROJECT_PACKAGES}
    assert dependencies
    for name, entry in dependencies.items():
        package, kind, short = name.split("/")
        installed = venv / "share" / package / kind / f"{short}.msg"
        assert Path(entry["path"]) == installed and Path(entry["prefix"]) == venv, name
        assert entry["text"] == installed.read_text() and entry["text"].strip(), name
        assert f"{kind}/{short}.msg" in entry["listing"], name
    assert "builtin_interfaces/Time stamp" in dependencies["std_msgs/msg/Header"]["text"]


def test_interface_paths_as_rosidl_runtime_py_gives_them(resolved):
    if not resolved["runtime_py"]:
        pytest.skip("rosidl_runtime_py is not installed (not on PyPI)")
    for name, entry in resolved["found"].items():
        assert entry["interface_path"] == entry["path"], name
