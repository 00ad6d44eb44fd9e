"""``python -m wb_ik``: feasibility of a plan from the command line."""

from __future__ import annotations

import pytest

from wb_ik.__main__ import main


def test_cli_tracks_a_motion_prints_the_report_and_plots(tmp_path, capsys):
    plot = tmp_path / "ik.png"
    assert main(["--motion", "crawl_quasi_static", "--robot", "solo12", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert "limit_violations" in out and out.rstrip().splitlines()[-2].startswith("feasible:")
    assert plot.stat().st_size > 10_000


def test_cli_reports_infeasible_plans_and_bad_input(tmp_path, capsys):
    weak = tmp_path / "ik.yaml"
    weak.write_text("robots: {solo12: {effort_limit: 0.05}}\n")
    assert main(["--motion", "crawl_quasi_static", "--robot", "solo12", "--config", str(weak)]) == 1
    assert "NOT FEASIBLE" in capsys.readouterr().out
    assert main(["--scenario", "no_such_scenario"]) == 2
    with pytest.raises(SystemExit) as error:
        main(["--motion", "no_such_motion"])
    assert error.value.code == 2
