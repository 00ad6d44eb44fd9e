"""Table II's records: a working JSON-lines file (not committed) and, once a run is
complete, its commit-ready gzip form; readers take either."""

from __future__ import annotations

import json
from pathlib import Path

from centroidal_lpg.experiments.debris_run import (FORMULATIONS, DebrisConfig, compressed_records,
                                                   publish_records, read_records, restore_records)


def _lines(config: DebrisConfig, seeds: dict[str, int]) -> list[dict]:
    results = {f: {"ocp_success": True, "ik_success": True, "ik_com_rms_m": 0.001, "solve_s": 1.0}
               for f in FORMULATIONS}
    return [{"set": s, "seed": seed, "config": config.key, "results": results}
            for s, count in seeds.items() for seed in range(count)]


def _write(path: Path, lines: list[dict]) -> None:
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))


def test_published_records_read_back_without_the_working_file(tmp_path):
    working = tmp_path / "debris_records.jsonl"
    lines = _lines(DebrisConfig(), {"simple": 2, "difficult": 1})
    _write(working, lines)
    with working.open("a") as sink:
        sink.write('{"set": "simple", "se')  # a run killed mid-line
    packed = publish_records(working)
    assert packed == compressed_records(working) == tmp_path / "debris_records.jsonl.gz"
    assert packed.read_bytes()[:2] == b"\x1f\x8b"  # gzip
    assert packed.stat().st_size < working.stat().st_size
    first = packed.read_bytes()
    assert publish_records(working).read_bytes() == first  # no timestamp: same records, same bytes
    working.unlink()
    assert read_records(working) == lines  # the working file's name finds the .gz
    assert read_records(packed) == lines
    assert read_records(tmp_path / "missing.jsonl") == []


def test_a_fresh_clone_resumes_from_the_committed_records(tmp_path):
    working = tmp_path / "debris_records.jsonl"
    lines = _lines(DebrisConfig(), {"simple": 3})
    _write(working, lines)
    publish_records(working)
    working.unlink()
    assert restore_records(working) == 3
    assert read_records(working) == lines
    _write(working, lines[:1])  # a working file of its own is never overwritten
    assert restore_records(working) == 0 and read_records(working) == lines[:1]


def test_the_summary_publishes_the_records_only_of_a_complete_run(tmp_path, capsys):
    from centroidal_lpg.experiments.__main__ import main

    working = tmp_path / "debris_records.jsonl"
    _write(working, _lines(DebrisConfig(), {"simple": 3, "difficult": 2}))
    assert main(["summarize", "--out", str(tmp_path), "--n", "3"]) == 0
    assert not compressed_records(working).exists()  # difficult has 2 of 3
    _write(working, _lines(DebrisConfig(), {"simple": 3, "difficult": 3}))
    assert main(["summarize", "--out", str(tmp_path), "--n", "3"]) == 0
    assert f"wrote {compressed_records(working)}" in capsys.readouterr().out
    assert read_records(compressed_records(working)) == read_records(working)
