"""Fixtures shared by the tests, and the markers of the fast lane.

- ``robot``, ``sequence``: TALOS and its flat walk (built once per module).
- ``ros_domain_id``: a DDS domain that no other test process on this machine
  holds (215-232, locked for the session with a file lock).
- ``ros`` / ``ros_mt``: a :class:`pipeline_fixtures.RosGraph` on that domain
  (an rclpy context, a single- / multi-threaded executor, the nodes to
  destroy, ``spin_until``), closed after the test.
- ``short_plan``: the two-step plan of the pipeline tests, as a YAML file.

Markers: a test module that imports rclpy or ``pipeline_fixtures`` (anywhere,
at module level or in a function) or a test that uses a ``ros`` fixture is
marked ``ros``; every test marked neither ``ros`` nor ``slow`` is marked
``unit``: ``make test-quick`` runs ``-m unit``, ``make test`` runs everything.
"""

from __future__ import annotations

import ast
import fcntl
import os
import tempfile
import time
from functools import lru_cache
from pathlib import Path
from typing import IO, Iterator

import pytest

from centroidal_lpg.robot import load_robot
from centroidal_lpg.scenario import load_scenario

# Above the band of pipeline_fixtures.domain_id_for (120-214); 232 is the highest domain
# whose Fast DDS ports stay below 65535.
DOMAINS = range(215, 233)
LOCK_DIR = Path(tempfile.gettempdir()) / "multicontact_lpg_dds_domains"
ROS_MODULES = ("rclpy", "pipeline_fixtures")


@pytest.fixture(scope="module")
def robot():
    return load_robot("talos")


@pytest.fixture(scope="module")
def sequence():
    return load_scenario("flat_walk").sequence


def _lock_domain(wait_s: float = 600.0) -> tuple[int, IO[str]]:
    """The first free domain of DOMAINS, starting at one chosen by the pid, and its held lock."""
    LOCK_DIR.mkdir(exist_ok=True)
    deadline = time.monotonic() + wait_s
    start = os.getpid() % len(DOMAINS)
    while True:
        for k in range(len(DOMAINS)):
            domain = DOMAINS[(start + k) % len(DOMAINS)]
            handle = open(LOCK_DIR / f"{domain}.lock", "w")
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            return domain, handle
        if time.monotonic() > deadline:
            raise RuntimeError(f"every DDS domain {DOMAINS.start}-{DOMAINS.stop - 1} is held by "
                               f"another test process ({LOCK_DIR})")
        time.sleep(1.0)


@pytest.fixture(scope="session")
def ros_domain_id() -> Iterator[int]:
    """A DDS domain for this test process alone [domain id]."""
    domain, handle = _lock_domain()
    try:
        yield domain
    finally:
        handle.close()  # releases the lock


def _graph(domain_id: int, multithreaded: bool) -> Iterator[object]:
    from pipeline_fixtures import RosGraph

    graph = RosGraph(domain_id, multithreaded=multithreaded)
    try:
        yield graph
    finally:
        graph.close()


@pytest.fixture
def ros(ros_domain_id: int) -> Iterator[object]:
    """A RosGraph with a single-threaded executor (spin it with ``ros.spin_until``)."""
    yield from _graph(ros_domain_id, multithreaded=False)


@pytest.fixture
def ros_mt(ros_domain_id: int) -> Iterator[object]:
    """A RosGraph with a multi-threaded executor (``ros_mt.spin_in_background()``)."""
    yield from _graph(ros_domain_id, multithreaded=True)


@pytest.fixture
def short_plan(tmp_path: Path) -> Path:
    """The two-step TALOS plan of the pipeline tests, written to a YAML file."""
    from pipeline_fixtures import SHORT_PLAN

    path = tmp_path / "two_steps.yaml"
    path.write_text(SHORT_PLAN)
    return path


@lru_cache(maxsize=None)
def _imports_ros(path: str) -> bool:
    """Whether the test file imports rclpy or pipeline_fixtures anywhere."""
    for node in ast.walk(ast.parse(Path(path).read_text(), path)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        if any(name.split(".")[0] in ROS_MODULES for name in names):
            return True
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        uses_ros = {"ros", "ros_mt", "ros_domain_id"} & set(getattr(item, "fixturenames", ()))
        if uses_ros or _imports_ros(str(item.path)):
            item.add_marker(pytest.mark.ros)
        if item.get_closest_marker("ros") is None and item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.unit)
