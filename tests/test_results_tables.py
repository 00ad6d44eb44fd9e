"""docs/results.md and README's headline table are what the benchmark JSONs give; the
README stays a guide (≤ 120 lines) and its and the docs' links resolve."""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tables() -> ModuleType:
    spec = importlib.util.spec_from_file_location(
        "results_tables", ROOT / "tests" / "benchmarks" / "results_tables.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    # dataclasses resolve the module's annotations through sys.modules.
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_generated_files_are_up_to_date() -> None:
    tables = _tables()
    assert (ROOT / "docs" / "results.md").read_text() == tables.results_markdown(), (
        "docs/results.md is stale: run python tests/benchmarks/results_tables.py")
    readme = (ROOT / "README.md").read_text()
    assert readme == tables.readme_with_headline(readme), (
        "README's headline table is stale: run python tests/benchmarks/results_tables.py")
    assert tables.main(["--check"]) == 0


def test_a_changed_json_changes_the_tables(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tables = _tables()
    before = tables.results_markdown()
    copy = tmp_path / "results"
    shutil.copytree(tables.RESULTS, copy, ignore=shutil.ignore_patterns("paper", "*.png"))
    data = json.loads((copy / "ik.json").read_text())
    data["robots"]["talos"]["step_median_s"] = 0.000777
    (copy / "ik.json").write_text(json.dumps(data))
    monkeypatch.setattr(tables, "RESULTS", copy)
    after = tables.results_markdown()
    assert after != before
    assert "talos 0.78 ms median" in after and "talos 0.78 ms median" not in before
    assert "| whole-body IK step (TALOS) | 0.78 ms median |" in tables.headline_markdown()


def test_every_table_names_its_command_machine_and_date() -> None:
    text = (ROOT / "docs" / "results.md").read_text()
    sections = text.split("\n## ")[1:]
    assert len(sections) == len(_tables().TABLES)
    for section in sections:
        assert "Command: `python " in section and "Machine: " in section and "Date: " in section
        assert "\n| " in section, section.splitlines()[0]


def test_readme_is_a_guide() -> None:
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 120
    for command in ("make demo", "make test", "make test-quick", "make serve"):
        assert f"\n{command} " in readme


def _links(path: Path) -> list[str]:
    # [text](target) outside code, without web addresses or in-page anchors.
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    return [t for t in re.findall(r"\]\(([^)\s]+)\)", text) if not re.match(r"[a-z]+:|#", t)]


@pytest.mark.parametrize("page", ["README.md", *sorted(
    str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))])
def test_links_resolve(page: str) -> None:
    path = ROOT / page
    missing = [t for t in _links(path) if not (path.parent / t.split("#")[0]).exists()]
    assert not missing, f"{page} links to missing files: {missing}"
