"""Fast start: the CLI's help and the light commands import no torch, OMPL or Ray (not timed: the
figures are in docs/performance.md, from scripts/bench/bench_startup.py)."""

import json
import subprocess
import sys

import pytest

HEAVY = ("torch", "ompl", "ray")

PROBE = """
import json, sys
argv = json.loads(sys.argv[1])
if argv is None:
    import rope_planning, rope_planning.models, rope_planning.planning, rope_planning.benchmark  # noqa: F401
    import rope_planning.models.config, rope_planning.learning.run_paths, rope_planning.sim  # noqa: F401
else:
    from rope_planning.cli.main import main
    try:
        main(argv)
    except SystemExit:
        pass
print(json.dumps(sorted(m for m in {heavy} if m in sys.modules)), file=sys.stderr)
"""


def _heavy_imported(argv: list[str] | None) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", PROBE.format(heavy=HEAVY), json.dumps(argv)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stderr.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], ["scene", "--help"], ["report", "--help"], ["inspect", "--help"],
                                  ["view", "--help"], ["plan", "--help"], ["train", "dynamics", "--help"]])
def test_help_imports_no_torch_ompl_ray(argv):
    assert _heavy_imported(argv) == []


def test_package_imports_are_light():
    """The packages' __init__s (models lazily, via PEP 562) pull in none of them."""
    assert _heavy_imported(None) == []


def test_light_commands_run_without_torch(tmp_path):
    """`scene` and `report` (a one-line error here) do their work without importing torch."""
    assert _heavy_imported(["scene", "--task", "dragging", "--kind", "free", "--out", str(tmp_path / "s.json")]) == []
    assert (tmp_path / "s.json").is_file()
    assert _heavy_imported(["report", str(tmp_path / "missing")]) == []


def test_lazy_models_namespace_still_exports():
    import rope_planning.models as models

    assert set(models.__all__) == set(models._EXPORTS)
    assert callable(models.load_model_bundle) and callable(models.default_models_dir)
    with pytest.raises(AttributeError):
        models.not_a_name  # noqa: B018
