"""``python -m wb_ik``: feasibility of a plan from the command line."""

from __future__ import annotations

import pytest

from wb_ik.__main__ import main


@pytest.mark.slow  # 75 s of make test-quick at load 6 (2026-12-18)
def test_cli_tracks_a_motion_reports_and_plots(tmp_path, capsys):
    # With an effort limit of 0.05 N m the crawl is tracked but not feasible.
    weak = tmp_path / "ik.yaml"
    weak.write_text("robots: {solo12: {effort_limit: 0.05}}\n")
    plot = tmp_path / "ik.png"
    code = main(["--motion", "crawl_quasi_static", "--robot", "solo12", "--config", str(weak), "--plot", str(plot)])
    out = capsys.readouterr().out
    assert code == 1 and "NOT FEASIBLE: torque" in out
    assert "limit_violations" in out and "contact_drift_m" in out
    assert plot.stat().st_size > 10_000


def test_cli_rejects_bad_input():
    assert main(["--scenario", "no_such_scenario"]) == 2
    with pytest.raises(SystemExit) as error:
        main(["--motion", "no_such_motion"])
    assert error.value.code == 2
