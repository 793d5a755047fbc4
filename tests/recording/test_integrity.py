"""Incomplete, gapped and damaged recordings: said so in the result, exit 4 unless --allow-partial.

Files are written by the project's MCAP writer (the recorder node's) and then
damaged byte by byte; each damaged file is read with the project's reader and
with the mcap library, as an independent check of what is and is not intact.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from iqv_metrics.bag.reader import read_recording
from iqv_metrics.evaluation import evaluate_cli
from iqv_metrics.evaluation.metrics import METRIC_KEYS, compute_metrics
from iqv_metrics.offline.engine import run

from synth import short_scenario, write_run


def _json(capsys, argv: list[str]) -> tuple[int, dict]:
    rc = evaluate_cli.main(argv)
    return rc, json.loads(capsys.readouterr().out)


def _cut(result, keep: np.ndarray):
    result.series = {k: v[keep] for k, v in result.series.items()}
    return result


@pytest.fixture(scope="module")
def scenario():
    return short_scenario(duration=20.0)


@pytest.fixture(scope="module")
def full_run(scenario):
    return run(scenario)


def test_run_stopped_at_20_percent_is_partial(tmp_path: Path, capsys, scenario, full_run) -> None:
    # a node SIGKILLed at 20 % of the scenario: the recorder still finishes its file
    n = scenario.steps + 1
    res = run(scenario)
    stop = int(0.2 * n)
    write_run(tmp_path / "killed.mcap", scenario, _cut(res, np.arange(n) < stop))
    rc, out = _json(capsys, [str(tmp_path / "killed.mcap"), "--json"])
    assert rc == evaluate_cli.EXIT_PARTIAL == 4
    assert out["complete"] is False and out["recording"]["complete"] is True  # the file itself is fine
    cov = out["coverage"]
    assert cov["t0"] == 0.0 and cov["tf"] == pytest.approx((stop - 1) * scenario.dt)
    assert cov["expected"] == [0.0, pytest.approx(scenario.steps * scenario.dt)]
    assert cov["missing_samples"] == n - stop and cov["gaps"] == []
    # the metrics are those of the part recorded
    prefix = {k: v[:stop] for k, v in full_run.series.items()}
    expected = compute_metrics(prefix, scenario.vessel)
    assert all(abs(out[k] - expected[k]) <= 1e-9 * abs(expected[k]) for k in METRIC_KEYS)
    assert _json(capsys, [str(tmp_path / "killed.mcap"), "--json", "--allow-partial"])[0] == 0
    # the text report says it, and where
    assert evaluate_cli.main([str(tmp_path / "killed.mcap")]) == 4
    text = capsys.readouterr().out
    assert "INCOMPLETE" in text and "PARTIAL: covers t = 0 .. " in text and "--allow-partial" in text


def test_gapped_run_lists_its_gaps(tmp_path: Path, capsys, scenario) -> None:
    n = scenario.steps + 1
    res = run(scenario)
    k = np.arange(n)
    write_run(tmp_path / "gaps.mcap", scenario, _cut(res, ~(((k >= 100) & (k < 150)) | (k == 300))))
    rc, out = _json(capsys, [str(tmp_path / "gaps.mcap"), "--json"])
    assert rc == 4 and out["complete"] is False
    dt = scenario.dt
    assert out["coverage"]["gaps"] == [
        [pytest.approx(99 * dt), pytest.approx(150 * dt)],
        [pytest.approx(299 * dt), pytest.approx(301 * dt)],
    ]
    assert out["coverage"]["missing_samples"] == 51
    # a complete run is complete
    write_run(tmp_path / "whole.mcap", scenario, run(scenario))
    rc, out = _json(capsys, [str(tmp_path / "whole.mcap"), "--json"])
    assert rc == 0 and out["complete"] is True and out["coverage"]["gaps"] == []
    assert out["recording"]["data_crc_ok"] is True


def _chunks(data: bytes) -> list[tuple[int, int, list[Message]]]:
    """(start, end, messages) of every chunk of an intact file, parsed with the mcap library's records."""
    out = []
    pos = 8
    while pos < len(data) - 8:
        opcode, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if opcode == 0x06:  # Chunk
            chunk = Chunk.read(ReadDataStream(io.BytesIO(data[pos + 9 : pos + 9 + length])))
            msgs = [r for r in breakup_chunk(chunk, validate_crc=True) if isinstance(r, Message)]
            out.append((pos, pos + 9 + length, msgs))
        pos += 9 + length
    return out


def _mcap_library_fails(path: Path) -> bool:
    try:
        for _ in StreamReader(str(path), validate_crcs=True).records:
            pass
    except (McapError, ValueError):
        return True
    return False


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, scenario, full_run) -> tuple[Path, bytes]:
    path = tmp_path_factory.mktemp("intact") / "run.mcap"
    write_run(path, scenario, full_run, chunk_size=64 * 1024)
    return path, path.read_bytes()


def test_manifest_bit_flip_is_detected(tmp_path: Path, capsys, scenario, recorded) -> None:
    path, data = recorded
    assert not _mcap_library_fails(path)
    at = data.index(b'"m11": 2234.5')
    damaged = bytearray(data)
    damaged[at + len('"m11": ')] ^= 0x03  # 2234.5 -> 1234.5
    bad = tmp_path / "manifest_flip.mcap"
    bad.write_bytes(bytes(damaged))
    assert _mcap_library_fails(bad)  # the data-section CRC (DataEnd) no longer matches
    rec = read_recording(bad)
    assert rec.data_crc_ok is False and not rec.skipped and len(rec.messages) == len(read_recording(path).messages)
    assert "manifest" in (rec.manifest_problem() or "")
    assert evaluate_cli.main([str(bad)]) == 2
    err = capsys.readouterr().err
    assert "iqv_manifest record fails its CRC" in err and "--scenario" in err
    # with the scenario given, the data (intact chunks) evaluate; the file is still reported as damaged
    scen = Path(__file__).resolve().parents[2] / "config" / "scenarios" / "sirene_linear_const.yaml"
    rc, out = _json(capsys, [str(bad), "--json", "--scenario", str(scen), "--set", "duration=20.0"])
    assert rc == 4 and out["recording"]["data_crc_ok"] is False
    assert abs(out["Km"] - compute_metrics(run(scenario).series, scenario.vessel)["Km"]) < 1e-9 * out["Km"]


@pytest.mark.parametrize("where", ["body", "length"])
def test_bad_chunk_is_skipped_alone(tmp_path: Path, capsys, scenario, recorded, where: str) -> None:
    path, data = recorded
    chunks = _chunks(data)
    assert len(chunks) >= 4
    start, end, lost = chunks[1]
    damaged = bytearray(data)
    if where == "body":
        damaged[(start + end) // 2] ^= 0x10
    else:
        damaged[start + 1 + 5] ^= 0x01  # the chunk's record length: 2^40 bytes more than the file
    bad = tmp_path / f"chunk_{where}.mcap"
    bad.write_bytes(bytes(damaged))
    assert _mcap_library_fails(bad)
    rec = read_recording(bad)
    assert len(rec.skipped) == 1 and rec.skipped[0].start == start
    if where == "length":
        assert rec.skipped[0].end > start  # resumed at the next chunk the summary's index lists
    expected = [m for _, _, msgs in chunks[:1] + chunks[2:] for m in msgs]
    assert [(m.log_time, m.data) for m in rec.messages] == [(m.log_time, m.data) for m in expected]
    assert rec.metadata and rec.manifest() is not None  # records outside the damaged chunk are kept
    rc, out = _json(capsys, [str(bad), "--json"])
    assert rc == 4 and out["complete"] is False and out["recording"]["skipped"]
    # the gap in the series is where the chunk's samples were
    stamps = sorted({m.log_time for m in lost})
    assert len(out["coverage"]["gaps"]) == 1
    assert out["samples"] == scenario.steps + 1 - out["coverage"]["missing_samples"]
    assert out["coverage"]["missing_samples"] >= len(stamps) // 4 - 1
    assert _json(capsys, [str(bad), "--json", "--allow-partial"])[0] == 0
