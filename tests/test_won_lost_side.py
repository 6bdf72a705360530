"""Won/lost names its side everywhere (issue 22 item 9): `report` text, HTML and JSON, and docs/results.md, give
won/lost from the row method's side against the baseline, and say so in the column header."""

import json
import re
from pathlib import Path

from rope_planning.benchmark.report_model import BenchmarkReport
from rope_planning.cli.main import main

RESULTS = Path(__file__).resolve().parent.parent / "docs" / "results.md"


def _run(tmp_path):
    """3 scenes: x solves s0 and s1, no-classifier solves s2 only -> x won 2, lost 1."""
    run = tmp_path / "run"
    run.mkdir()
    dists = {"x": [0.01, 0.02, 0.3], "no-classifier": [0.2, 0.3, 0.01]}
    lines = [{"scene": f"s{i}", "method": m, "record": {"method": m, "final_distance": d[i], "success": d[i] <= 0.05,
                                                      "time_spent": 1.0, "recoveries": [], "attempts": []}}
             for m, d in dists.items() for i in range(3)]
    (run / "trials.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
    return run


def test_report_text_html_and_json_give_won_lost_from_the_method_side(tmp_path, capsys):
    run, page, out = _run(tmp_path), tmp_path / "r.html", tmp_path / "r.json"
    assert main(["report", str(run), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "| won/lost (method vs no-classifier) |" in text
    assert re.search(r"^\| x \| 3 \|.*\| 2/1 of 3 \|", text, re.M), text
    assert "vs no-classifier: won/lost" not in text
    report = json.loads(out.read_text())
    (comp,) = report["comparisons"]
    assert (comp["method"], comp["baseline"], comp["method_won"], comp["method_lost"]) == ("x", "no-classifier", 2, 1)
    assert BenchmarkReport.from_dict(report).comparisons[0].only_method == 2  # the side keys read back
    assert main(["report", str(run), "--html", str(page), "--baseline", "x"]) == 0
    html = page.read_text()
    assert "won/lost (method vs x)" in html and "1/2 of 3" in html  # no-classifier's side against x


def test_results_md_tables_say_the_same_side():
    text = RESULTS.read_text()
    headers = [line for line in text.splitlines() if line.startswith("|") and re.search(r"won ?/ ?lost", line)]
    assert len(headers) >= 5
    for line in headers:
        assert re.search(r"\| won/lost \((method|batched_rrt) vs [^)]+\) \|", line), line
    assert "classifier+recovery won / lost" not in text and "vs no-classifier: won/lost" not in text
    # the dragging classifier row against classifier+recovery: the method won 1 scene and lost 7
    assert "| classifier | 86 % | 1 / 7 | 0.070 | 0.028 |" in text
