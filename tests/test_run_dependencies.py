"""A model run names the runs it was trained against by path and checksum (config.yaml); `evaluate`
resolves them from that: a changed run is refused with one line, a missing one is looked for among the
run's siblings by checksum only (never by name), an explicit --dynamics/--classifier wins."""

import pytest
import torch
import yaml

from rope_planning.cli.error_advice import cli_message
from rope_planning.errors import RopePlanningError
from rope_planning.learning.run_paths import dependency, recorded_checksum
from rope_planning.models.config import load_config
from rope_planning.models.dynamics import LearnedDynamics
from rope_planning.tasks import make_task


def _dynamics(seed: int) -> LearnedDynamics:
    torch.manual_seed(seed)
    model = LearnedDynamics(make_task("dragging"), load_config("dynamics", overrides=["hidden=[8]"]), "ds")
    for p in model.net.parameters():  # the network seeds its own initialisation: make the two differ
        p.data.normal_()
    return model


def _run(tmp_path, recorded: dict):
    run = tmp_path / "classifier"
    run.mkdir()
    (run / "config.yaml").write_text(yaml.safe_dump(recorded))
    return run


def test_the_recorded_run_is_found_by_path_and_checked_by_checksum(tmp_path):
    trained = _dynamics(0)
    trained.save(tmp_path / "elsewhere" / "dyn")
    assert recorded_checksum(tmp_path / "elsewhere" / "dyn") == trained.checksum
    run = _run(tmp_path, {"dynamics": str(tmp_path / "elsewhere" / "dyn"), "dynamics_sha256": trained.checksum})
    assert dependency(run, "dynamics", None) == tmp_path / "elsewhere" / "dyn"
    explicit = tmp_path / "mine"
    assert dependency(run, "dynamics", explicit) == explicit  # an explicit run is taken as given


def test_a_changed_run_is_refused_with_both_checksums(tmp_path):
    trained, other = _dynamics(0), _dynamics(1)
    trained.save(tmp_path / "original")
    other.save(tmp_path / "dyn")  # the named place now holds another model
    run = _run(tmp_path, {"dynamics": str(tmp_path / "dyn"), "dynamics_sha256": trained.checksum})
    with pytest.raises(RopePlanningError) as e:
        dependency(run, "dynamics", None)
    msg = cli_message(e.value)  # the line the CLI prints: the facts, then the flag that resolves them
    assert "holds another model" in msg and "\n" not in msg and msg.endswith("pass --dynamics RUN")
    assert other.checksum[:12] in msg and trained.checksum[:12] in msg


def test_a_missing_run_is_found_beside_by_checksum_never_by_name(tmp_path):
    trained, other = _dynamics(0), _dynamics(1)
    trained.save(tmp_path / "away" / "dyn")  # not beside the run (one folder deeper)
    other.save(tmp_path / "dynamics")  # named like the run it needs, but another model: never taken
    run = _run(tmp_path, {"dynamics": str(tmp_path / "gone"), "dynamics_sha256": trained.checksum})
    with pytest.raises(RopePlanningError, match=r"the dynamics run .*gone that .* is missing, and no run beside") as e:
        dependency(run, "dynamics", None)
    assert cli_message(e.value).endswith(f"(sha256 {trained.checksum[:12]}): pass --dynamics RUN")
    trained.save(tmp_path / "zz_copy")  # a sibling holding the very model, under any name: found by its checksum
    assert dependency(run, "dynamics", None) == tmp_path / "zz_copy"
    bare = tmp_path / "bare"
    bare.mkdir()
    with pytest.raises(RopePlanningError, match="does not name the classifier run"):
        dependency(bare, "classifier", None)


def test_a_relative_recorded_path_is_relative_to_the_run(tmp_path):
    trained = _dynamics(0)
    trained.save(tmp_path / "build" / "runs" / "dyn")
    run = tmp_path / "build" / "runs" / "classifier"
    run.mkdir()
    (run / "config.yaml").write_text(yaml.safe_dump({"dynamics": "../dyn", "dynamics_sha256": trained.checksum}))
    assert dependency(run, "dynamics", None) == run / "../dyn"
