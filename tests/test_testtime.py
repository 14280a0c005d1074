"""The test command's timing tool (pclast_lite.testtime): JUnit counts, the record, the CLI."""

import json

import pytest

from pclast_lite import testtime

JUNIT = """<?xml version="1.0" encoding="utf-8"?>
<testsuites><testsuite name="pytest" errors="1" failures="2" skipped="3" tests="40"
time="123.45"></testsuite></testsuites>"""


def test_junit_counts_are_read_from_the_report(tmp_path):
    path = tmp_path / "junit.xml"
    path.write_text(JUNIT)
    assert testtime._junit_counts(path) == {
        "tests": 40,
        "failures": 2,
        "errors": 1,
        "skipped": 3,
        "pytest_seconds": 123.5,
    }


def test_the_slowest_items_are_listed_slowest_first(tmp_path):
    path = tmp_path / "junit.xml"
    path.write_text(
        '<testsuites><testsuite name="pytest" tests="3" time="9">'
        '<testcase classname="tests.test_a" name="fast" time="0.5"/>'
        '<testcase classname="notebooks/05.ipynb" name="Cell 3" time="7.04"/>'
        '<testcase classname="tests.test_b" name="mid" time="1.5"/>'
        "</testsuite></testsuites>"
    )
    assert testtime._by_file(path) == {
        "notebooks/05.ipynb": 7.0,
        "tests.test_b": 1.5,
        "tests.test_a": 0.5,
    }
    assert testtime._slowest(path, 2) == [
        ["notebooks/05.ipynb::Cell 3", 7.0],
        ["tests.test_b::mid", 1.5],
    ]


def test_each_run_is_appended_to_the_record(tmp_path, monkeypatch):
    monkeypatch.setattr(testtime, "results_path", lambda: tmp_path / "test_command.json")
    testtime.record({"status": 0, "wall_seconds": 1.0})
    testtime.record({"status": 1, "wall_seconds": 2.0})
    runs = json.loads((tmp_path / "test_command.json").read_text())["runs"]
    assert [r["wall_seconds"] for r in runs] == [1.0, 2.0]


def test_the_command_line_refuses_no_runs(capsys):
    with pytest.raises(SystemExit) as stop:
        testtime.main(["--runs", "0"])
    assert stop.value.code == 2 and "--runs must be at least 1" in capsys.readouterr().err
