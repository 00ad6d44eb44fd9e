"""The layering of docs/architecture.md: the import-linter contracts hold, and they can break.

Also the import-graph reader behind the design doc's list of cycles
(``tests/import_graph.py``), on a small package tree written here.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from import_graph import (SRC, build_graph, cycles, directory_of, module_files, same, target_layer,
                          top_level)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / ".importlinter"


def _lint(src: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    """``lint-imports`` on the packages found first in ``src``, without a cache on disk."""
    env = dict(os.environ, PYTHONPATH=str(src))
    return subprocess.run(
        [sys.executable, "-c", "import sys; from importlinter.cli import lint_imports; "
         f"sys.exit(lint_imports(config_filename={str(CONFIG)!r}, no_cache=True, no_logo=True))"],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_contracts_hold() -> None:
    result = _lint(SRC, ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "0 broken" in result.stdout
    # Every contract of the file ran (none silently skipped).
    assert result.stdout.count("KEPT") == CONFIG.read_text().count("[importlinter:contract:")


def test_a_core_module_importing_rclpy_breaks_the_contract(tmp_path: Path) -> None:
    copy = tmp_path / "src"
    shutil.copytree(SRC, copy, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    # An import inside a function, the kind that hides a dependency from a reader.
    with (copy / "centroidal_lpg" / "dynamics.py").open("a") as f:
        f.write("\n\ndef _spin():\n    import rclpy\n    return rclpy\n")
    result = _lint(copy, tmp_path)
    assert result.returncode == 1, result.stdout + result.stderr
    assert "centroidal_lpg.dynamics -> rclpy" in result.stdout
    # The core's contract breaks, and with it each layer that imports the core without ROS.
    broken = " ".join(result.stdout.split()).split("Broken contracts")[0]
    assert "The core never imports ROS, the adapters, the libraries above it or the applications BROKEN" in broken
    assert "Inside the core, modules import downwards only KEPT" in broken


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_graph_finds_circles_hidden_in_functions(tmp_path: Path) -> None:
    _write(tmp_path, {
        "a/__init__.py": "",
        "a/x.py": "from . import y\nfrom .sub.z import thing\n",
        "a/y.py": "def late():\n    from a import x\n    return x\n",
        "a/sub/__init__.py": "",
        "a/sub/z.py": "import os\nthing = 1\n\ndef back():\n    from ...b import w\n",
        "b/__init__.py": "",
        "b/w.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from a.x import y\n",
    })
    edges = build_graph(tmp_path, ("a", "b"))
    found = {(e.source, e.target): e for e in edges}
    # No edge to the standard library; one edge per statement.
    assert set(found) == {("a.x", "a.y"), ("a.x", "a.sub.z"), ("a.y", "a.x"),
                          ("a.sub.z", "b.w"), ("b.w", "a.x")}
    assert len(edges) == 5
    assert found["a.y", "a.x"].in_function and not found["a.x", "a.y"].in_function
    assert found["b.w", "a.x"].type_only and not found["a.sub.z", "b.w"].type_only
    # x <-> y, and x -> sub.z -> b.w -> x: one strongly connected component.
    assert [component for component, _ in cycles(edges, same)] == [["a.sub.z", "a.x", "a.y", "b.w"]]
    # Folders: a -> a.sub -> b -> a.
    folders = cycles(edges, directory_of(module_files(tmp_path, ("a", "b"))))
    assert [component for component, _ in folders] == [["a", "a.sub", "b"]]
    packages = cycles(edges, top_level)
    assert [component for component, _ in packages] == [["a", "b"]]
    assert {(e.source, e.target) for e in packages[0][1]} == {("a.sub.z", "b.w"), ("b.w", "a.x")}


def test_graph_without_cycles_reports_none(tmp_path: Path) -> None:
    _write(tmp_path, {"a/__init__.py": "", "a/x.py": "from . import y\n", "a/y.py": "import math\n"})
    edges = build_graph(tmp_path, ("a",))
    assert [(e.source, e.target) for e in edges] == [("a.x", "a.y")]
    assert cycles(edges, same) == [] and cycles(edges, top_level) == []


def test_every_module_has_a_target_layer() -> None:
    # docs/architecture.md places every module; a new one needs its place in TARGET_LAYERS.
    layers = {module: target_layer(module) for module in module_files()}
    assert set(layers.values()) == {0, 1, 2, 3}
    assert layers["centroidal_lpg.ocp.problem"] == 0 and layers["wb_ik.ik"] == 1
    assert layers["centroidal_lpg.nodes.lpg_node"] == 2 and layers["wb_ik.sim.node"] == 2
    assert layers["centroidal_lpg.run"] == 3 and layers["centroidal_lpg.bag.check"] == 3
