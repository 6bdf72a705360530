"""Unreadable trials.jsonl lines read as plain sentences naming the file and the line: a binary line,
a string where a distance or a count belongs, a missing field (`report` and `load_trials`)."""

import json

import pytest

from rope_planning.benchmark.report import load_trials
from rope_planning.benchmark.trial_log import TrialLog, TrialLogError
from rope_planning.cli.main import main


def _entry(scene, dist=0.02, **record):
    return {"scene": scene, "method": "classifier", "task": "dragging",
            "record": {"final_distance": dist, "time_spent": 3.0, "attempts": [{"status": "exact"}],
                       "recoveries": [], **record}}


def _write(tmp_path, lines):
    (tmp_path / "trials.jsonl").write_bytes(b"".join(lines))
    return tmp_path / "trials.jsonl"


def _line(entry) -> bytes:
    return json.dumps(entry).encode() + b"\n"


def _report_error(capsys, run):
    assert main(["report", str(run)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_a_binary_line_is_not_text(tmp_path, capsys):
    file = _write(tmp_path, [_line(_entry("a")), _line(_entry("b")), b"\x00\x00\x00{\xff\xfe binary\n"])
    message = f"{file}:3: corrupt line, not text (UTF-8)"
    with pytest.raises(TrialLogError) as e:
        TrialLog(file).read()
    assert str(e.value) == message
    assert _report_error(capsys, tmp_path) == f"rope-planning report: error: {message}"


def test_a_line_that_is_not_json_names_the_column(tmp_path):
    file = _write(tmp_path, [_line(_entry("a")), b'{"scene": "b", oops}\n'])
    with pytest.raises(TrialLogError, match=r":2: corrupt line, not JSON \(Expecting property name enclosed in "
                                            r"double quotes at column 16\)$"):
        TrialLog(file).read()


@pytest.mark.parametrize("record, expected", [
    ({"final_distance": "far"}, "final_distance must be a number, got 'far'"),
    ({"final_distance": [0.1] * 1000}, "final_distance must be a number, got [0.1, 0.1, 0.1, 0.1, 0.1, ...]"),
    ({"time_spent": "slow"}, "time_spent must be a number, got 'slow'"),
    ({"n_attempts": "many"}, "n_attempts must be a whole number, got 'many'"),
    ({"n_recoveries": None}, "n_recoveries must be a whole number, got None"),
])
def test_a_value_of_the_wrong_type_names_line_and_field(tmp_path, capsys, record, expected):
    bad = _entry("c")
    bad["record"] |= record
    # a blank line and a trial of another task come first: the line number is the file's, not the entry's
    file = _write(tmp_path, [_line(_entry("a")), b"\n", _line(_entry("b") | {"task": "dual"}), _line(bad)])
    (tmp_path / "run.json").write_text(json.dumps({"task": "dragging"}))
    with pytest.raises(Exception) as e:
        load_trials(tmp_path)
    assert str(e.value) == f"{file} line 4: {expected}"
    assert _report_error(capsys, tmp_path) == f"rope-planning report: error: {file} line 4: {expected}"


def test_a_missing_distance_is_named(tmp_path):
    bad = _entry("b")
    del bad["record"]["final_distance"]
    file = _write(tmp_path, [_line(_entry("a")), _line(bad)])
    with pytest.raises(Exception, match=f"^{file} line 2: the trial has no final_distance$"):
        load_trials(tmp_path)


def test_good_lines_still_read(tmp_path):
    _write(tmp_path, [_line(_entry("a")), _line(_entry("b", None)), _line(_entry("c", 0.5, stop_reason="dropped"))])
    trials, _, _ = load_trials(tmp_path)
    assert [t.final_distance for t in trials] == [0.02, float("inf"), float("inf")]
    assert [t.attempts for t in trials] == [1, 1, 1] and trials[2].dropped
