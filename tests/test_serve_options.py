"""serve's options: a params file sets what the command line leaves out, and every node gets it."""

from __future__ import annotations

from pathlib import Path

import pytest

from centroidal_lpg.serve import DEFAULT_HORIZON, DEFAULT_RATE, node_processes, parse_args

EXAMPLE = Path(__file__).resolve().parents[1] / "config" / "params" / "example.yaml"


def _command(nodes, name: str) -> list[str]:
    return next(node.command for node in nodes if node.name == name)


def test_without_flags_the_nodes_keep_their_own_defaults():
    options = parse_args([])
    assert (options.rate, options.horizon) == (DEFAULT_RATE, DEFAULT_HORIZON)
    nodes = node_processes(options, Path("bag"))
    for name in ("lpg", "ik", "contact_sequence"):
        command = _command(nodes, name)
        assert "--rate" not in command and "--horizon" not in command and "--params-file" not in command


def test_a_params_file_reaches_every_node_and_a_given_flag_still_wins():
    import yaml

    lpg = yaml.safe_load(EXAMPLE.read_text())["/**/lpg"]["ros__parameters"]
    options = parse_args(["--params-file", str(EXAMPLE), "--horizon", "1.0"])
    # the values serve itself needs (ready line, the sim's lead) are the file's unless a flag is given
    assert (options.rate, options.horizon) == (lpg["rate"], 1.0)
    nodes = node_processes(options, Path("bag"))
    for name in ("lpg", "ik", "viz", "contact_sequence"):
        command = _command(nodes, name)
        at = command.index("--ros-args")
        assert command[at + 1:at + 3] == ["--params-file", str(EXAMPLE)], command
        assert "--rate" not in command  # the file's rate applies
    assert _command(nodes, "lpg")[_command(nodes, "lpg").index("--horizon") + 1] == "1.0"
    assert "--horizon" in _command(nodes, "contact_sequence")


def test_sim_nodes_get_sim_time_and_the_params_file_in_one_ros_args_section():
    options = parse_args(["--sim", "--scenario", "flat_walk", "--params-file", str(EXAMPLE)])
    command = _command(node_processes(options, Path("bag")), "lpg")
    assert command.count("--ros-args") == 1
    tail = command[command.index("--ros-args"):]
    assert "use_sim_time:=true" in tail and str(EXAMPLE) in tail


def test_a_missing_params_file_is_refused_at_once(capsys):
    with pytest.raises(SystemExit):
        parse_args(["--params-file", "/nonexistent/params.yaml"])
    assert "no such file" in capsys.readouterr().err


class _FakeWatcher:
    """The rclpy node the supervisor reports through, without ROS."""

    def __init__(self) -> None:
        self.published: list = []

    def create_publisher(self, *_):
        return type("Publisher", (), {"publish": lambda _, msg: self.published.append(msg)})()

    def get_clock(self):
        import rclpy.clock

        return rclpy.clock.Clock()


class _Dead:
    returncode = -9

    def poll(self) -> int:
        return self.returncode


def test_a_restarted_contact_sequence_does_not_admit_the_start_scenario_again(monkeypatch):
    from centroidal_lpg.serve import Supervisor

    watcher = _FakeWatcher()
    supervisor = Supervisor(parse_args(["--scenario", "flat_walk"]), watcher)
    spawned = []
    monkeypatch.setattr(supervisor, "_spawn", lambda node: spawned.append(list(node.command)))
    for node in supervisor.nodes:
        node.process = _Dead() if node.name in ("contact_sequence", "viz") else type(
            "Alive", (), {"poll": lambda _: None})()
    supervisor.check()
    restarted = {command[2]: command for command in spawned}
    # the walk ran already: admitted again, it would restart from its first stance
    assert "--scenario" not in restarted["centroidal_lpg.nodes.contact_sequence_node"]
    assert "flat_walk" in restarted["centroidal_lpg.nodes.viz_node"]  # the viz still draws its terrain
    assert [m.error_reason for m in watcher.published] == ["node_died", "node_died"]
