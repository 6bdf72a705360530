"""The README's Guide runs as written: its "Try it small" block, command by command, exactly as
written, in a fresh folder; and that block is the Guide's main block with only the sizes shrunk.

The shrink is a list of regular expressions on flags (SIZES below is the whole substitution):

    --trajectories N -> 6, --workers N -> 1 (in-process), train ... + train.max_epochs=1,
    plan / benchmark + --budget 4 (seconds), benchmark + --max-scenes 1.

The commands run in-process (`rope_planning.cli.main.main(argv)`), in a temporary folder whose
`data/` links to the repository's (the Guide's suite path is relative to a clone).
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

from rope_planning.cli.main import main

REPO = Path(__file__).resolve().parents[1]

# (pattern, replacement) applied in order to each command line; a pattern that matches no command
# fails the test, so the substitution cannot silently stop applying when the Guide changes.
SIZES: list[tuple[str, str]] = [
    (r"--trajectories \d+", "--trajectories 6"),
    (r"--workers \d+", "--workers 1"),
    (r"^(rope-planning train .*)$", r"\1 train.max_epochs=1"),
    (r"^(rope-planning (?:plan|benchmark) .*)$", r"\1 --budget 4"),
    (r"^(rope-planning benchmark .*)$", r"\1 --max-scenes 1"),
]
OUTPUT_FLAGS = ("--out", "--mjcf", "--html", "--json", "--record", "--plot", "--csv")


def _commands(text: str, where: str) -> list[str]:
    block = re.search(r"```bash\n(.*?)```", text, re.S)
    assert block, f"{where} has no ```bash block"
    return [line.strip() for line in block.group(1).splitlines() if line.strip() and not line.startswith("#")]


def guide_commands(readme: str) -> list[str]:
    """The command lines of the first ```bash block of the README's '## Guide' section."""
    return _commands(readme.split("\n## Guide\n", 1)[1].split("\n## ", 1)[0], "the Guide")


def small_commands(readme: str) -> list[str]:
    """The command lines of the ```bash block of the Guide's '### Try it small' part."""
    section = readme.split("\n## Guide\n", 1)[1].split("\n## ", 1)[0]
    assert "\n### Try it small\n" in section, "the Guide has no '### Try it small' part"
    return _commands(section.split("\n### Try it small\n", 1)[1], "Try it small")


def shrink(commands: list[str]) -> list[str]:
    out = list(commands)
    for pattern, replacement in SIZES:
        hits = [i for i, c in enumerate(out) if re.search(pattern, c)]
        assert hits, f"size substitution {pattern!r} matches no Guide command"
        for i in hits:
            out[i] = re.sub(pattern, replacement, out[i])
    return out


def test_guide_commands_parse():
    commands = guide_commands((REPO / "README.md").read_text())
    assert len(commands) >= 12 and all(c.startswith("rope-planning ") for c in commands)
    verbs = [c.split()[1] for c in commands]
    for verb in ("scene", "view", "collect", "inspect", "train", "evaluate", "plan", "benchmark", "report"):
        assert verb in verbs, verb
    assert verbs.index("collect") < verbs.index("train") < verbs.index("plan") < verbs.index("report")


def test_try_it_small_is_the_guide_with_only_its_sizes_shrunk():
    readme = (REPO / "README.md").read_text()
    assert small_commands(readme) == shrink(guide_commands(readme))
    knobs = "`--trajectories 6` (data),\n`train.max_epochs=1` (training), `--budget 4`"
    assert readme.count(knobs) == 1


def test_try_it_small_runs_top_to_bottom(tmp_path, monkeypatch, capsys):
    """The "Try it small" block, each command exactly as the README writes it."""
    commands = small_commands((REPO / "README.md").read_text())
    (tmp_path / "data").symlink_to(REPO / "data")
    monkeypatch.chdir(tmp_path)
    for command in commands:
        argv = shlex.split(command)[1:]
        code = main(argv)
        captured = capsys.readouterr()
        assert code == 0, f"{command}\nexit {code}\n{captured.out[-2000:]}\n{captured.err[-2000:]}"
        for flag in OUTPUT_FLAGS:
            if flag in argv:
                path = tmp_path / argv[argv.index(flag) + 1]
                assert path.exists(), f"{command}: {path} not written"
    for name in ("dynamics", "classifier", "recovery"):
        assert (tmp_path / "runs" / "models" / name / "model.safetensors").is_file()
    html = (tmp_path / "report.html").read_text()
    assert "<table" in html and "classifier" in html
    rows = (tmp_path / "trials.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 2  # header + one scene x two methods


def test_plan_task_disagreeing_with_scene_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["scene", "--task", "dragging", "--seed", "0", "--out", "s.json"]) == 0
    capsys.readouterr()
    assert main(["plan", "--scene", "s.json", "--task", "dual"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'dragging' scene, not 'dual'" in err[0], err


def test_plan_uses_the_scenes_task_config(tmp_path, monkeypatch, capsys):
    """`plan` builds the task from the scene's stored task_config (not from defaults or a flag)."""
    import json

    from rope_planning.cli import plan_cmd

    monkeypatch.chdir(tmp_path)
    assert main(["scene", "--task", "dragging", "--seed", "0", "--out", "s.json"]) == 0
    d = json.loads((tmp_path / "s.json").read_text())
    d["task_config"]["options"]["max_step"] = 0.5 * d["task_config"]["options"]["max_step"]
    (tmp_path / "s.json").write_text(json.dumps(d))
    seen = {}

    def models(task, directory):
        seen["task"] = task
        raise plan_cmd.RopePlanningError("stop here")

    monkeypatch.setattr(plan_cmd, "load_models", models)
    assert main(["plan", "--scene", "s.json", "--method", "no-classifier"]) == 1
    assert seen["task"].options.max_step == d["task_config"]["options"]["max_step"]
