"""No page the project writes runs content injected through a file: a method name, a scene file name
or a stop reason holding `</script><script>...` or `<img src=x onerror=...>` is shown as text.

Every page kind (`view`, `plan`, `report`, `demo`) is written with such values and opened in headless
Chromium, which dumps the DOM after the page's scripts ran: an injected handler would have set
`data-xss` on the root element. A control page that does put the same value in `innerHTML` must set it,
so the check can see injected script. Skipped, with the reason, only where no Chromium is installed.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from rope_planning.benchmark.runner import TRIALS_FILE, run_benchmark
from rope_planning.benchmark.suites import SUITE_MANIFEST, load_suite, make_suite
from rope_planning.benchmark.trial_functions import noop_trial
from rope_planning.cli import demo_cmd, plan_cmd
from rope_planning.cli.main import main
from rope_planning.planning.kinematic_models import kinematic_models
from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task
from rope_planning.viz import plan_html
from rope_planning.viz.page_panels import outcome_html
from rope_planning.viz.script_json import script_json

MARK = "document.documentElement.setAttribute('data-x'+'ss',"  # split: the page's text never holds data-xss
IMG = f"<img src=x onerror=\"{MARK}'img')\">"  # no '/': it is also a file name
SCRIPT = f"</script><script>{MARK}'script')</script>"
METHOD = f"m{SCRIPT}{IMG}"
STOP = f"budget{SCRIPT}{IMG}\u2028"
SCENE_FILE = f"{IMG}.json"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def test_script_json_escapes_what_could_end_a_script():
    text = script_json({"m": SCRIPT + "&\u2028\u2029", "n": [1.5, None]})
    assert not set("<>&\u2028\u2029") & set(text)
    assert json.loads(text) == {"m": SCRIPT + "&\u2028\u2029", "n": [1.5, None]}


def _dump_dom(pages: dict[str, Path], profile: Path) -> dict[str, str]:
    """Each page's DOM after its scripts ran, from headless Chromium (one process per page, in parallel)."""
    procs = {}
    for name, page in pages.items():
        cmd = [CHROMIUM, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               "--disable-gpu", "--no-first-run", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", f"--user-data-dir={profile / name}", "--virtual-time-budget=4000", "--dump-dom",
               page.resolve().as_uri()]
        procs[name] = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    return {name: p.communicate(timeout=180)[0] for name, p in procs.items()}


@pytest.fixture()
def kinematic(monkeypatch):
    """`plan` and `demo` on kinematic stand-in models, under an extension budget (no wall clock)."""
    monkeypatch.setattr(plan_cmd, "load_models", lambda task, directory: kinematic_models(task))
    wall = plan_cmd.planner_config

    def counted(args):
        return wall(args).replace(budget_kind="extensions", attempt_extensions=300, trial_extensions=600)

    monkeypatch.setattr(plan_cmd, "planner_config", counted)
    monkeypatch.setattr(demo_cmd, "planner_config", counted)


def _report_run(root: Path) -> Path:
    """A benchmark run whose scene file, method and stop reason hold the payloads (as an edited shared
    run folder would)."""
    make_suite("dragging", root / "suite", n_scenes=1)
    (root / "suite" / SUITE_MANIFEST).unlink()
    (root / "suite" / "scene_000.json").rename(root / "suite" / SCENE_FILE)
    run_benchmark(load_suite(root / "suite"), ["no-classifier"], root / "run", noop_trial, "noop", budget_s=5,
                  progress=False)
    trials = root / "run" / TRIALS_FILE
    entries = [json.loads(line) for line in trials.read_text().splitlines()]
    for e in entries:
        e["method"] = e["record"]["method"] = METHOD
        e["record"]["stop_reason"] = STOP
    trials.write_text("".join(json.dumps(e) + "\n" for e in entries))
    return root / "run"


def test_no_page_runs_injected_script(kinematic, monkeypatch, tmp_path, capsys):
    if CHROMIUM is None:
        pytest.skip("no Chromium installed (Debian: apt-get install chromium); the pages' escaping is not "
                    "checked in a browser here")
    task = make_task("dragging")
    scene = generate_scene(task, "cluttered", 1)
    scene_path = tmp_path / SCENE_FILE
    scene.save(scene_path)
    out = tmp_path / "pages"
    out.mkdir()
    pages = {name: out / f"{name}.html" for name in ("view", "plan", "plan_page", "report")}

    assert main(["view", "--scene", str(scene_path), "--html", str(pages["view"])]) == 0
    assert main(["plan", "--scene", str(scene_path), "--method", "no-classifier", "--budget", "5", "--quiet",
                 "--html", str(pages["plan"])]) == 0
    states = [scene.start, scene.start]
    pages["plan_page"].write_text(plan_html(task, scene, None, None, states, info={
        "file": SCENE_FILE, "method": METHOD, "outcome": outcome_html(False, STOP)}))
    monkeypatch.setattr(demo_cmd, "demo_scene_path", lambda name: scene_path)
    assert main(["demo", "--out", str(out / "demo"), "--tasks", "dragging", "--budget", "5", "--quiet"]) == 0
    pages["demo"] = out / "demo" / "dragging_replay.html"
    assert main(["report", str(_report_run(tmp_path)), "--html", str(pages["report"])]) == 0
    capsys.readouterr()

    control = out / "control.html"  # the same value put in with innerHTML: the check must see it run
    control.write_text(pages["view"].read_text().replace(
        "</body>", f'<div id="c"></div><script>document.getElementById("c").innerHTML = {script_json(IMG)};'
                   "</script></body>"))
    doms = _dump_dom({**pages, "control": control}, tmp_path / "profiles")
    assert 'data-xss="img"' in doms.pop("control"), "Chromium ran no injected handler on the control page"
    for name, dom in doms.items():
        ran = "data-shown=" if name == "report" else "data-commands="
        assert ran in dom, f"{name}: the page's own script did not run to its end"
        assert "data-xss" not in dom, f"{name}: injected script ran"
        assert "onerror=" in dom, f"{name}: the payload is not on the page, so this check saw nothing"
    assert 'data-shown="0"' in doms["report"]  # the replay's info panel was filled (with textContent)
    assert "m&lt;/script&gt;&lt;script&gt;" in doms["report"].split('id="rp-info"')[1]
