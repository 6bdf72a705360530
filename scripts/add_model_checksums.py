"""Record in the shipped classifier and recovery checkpoints which dynamics (and classifier)
checkpoint they were trained against, for models saved before that field existed.

    python scripts/add_model_checksums.py            # data/models/dragging and data/models/dual
    python scripts/add_model_checksums.py DIR ...    # other model folders (dynamics/, classifier/, recovery/)

For each folder: the classifier gets `extra.dynamics_sha256` = the SHA-256 of `dynamics/` as shipped,
the recovery model `extra.dynamics_sha256` and `extra.classifier_sha256` (the classifier's new
SHA-256). Only the JSON header changes: the tensors are copied bit for bit and the header's own
SHA-256 is recomputed, and `extra.checksums_added_by` names this script. It refuses unless the
provenance the checkpoints already hold agrees: the classifier's `dynamics_dataset_id` is the
dynamics' dataset id and all three were trained on the runs of one build (the `dynamics` /
`classifier` run paths recorded in their extra fields end in the same build folder). Running it
again changes nothing; a recorded checksum that differs is an error, never overwritten.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml
from safetensors import safe_open
from safetensors.torch import save_file

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from rope_planning.atomic_files import atomic_save, atomic_write_text  # noqa: E402
from rope_planning.models.checkpoint import META_KEY, _digest, load_checkpoint  # noqa: E402


def _read(path: Path) -> tuple[dict, dict]:
    with safe_open(str(path), framework="pt") as f:
        meta = json.loads(f.metadata()[META_KEY])
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    return meta, tensors


def _add(path: Path, fields: dict[str, str]) -> str:
    """Add `fields` to the checkpoint's `extra` (verified first); returns its (new) SHA-256."""
    load_checkpoint(path, _read(path)[0]["kind"])  # refuses a damaged or edited file
    meta, tensors = _read(path)
    extra = meta["extra"]
    clash = {k: extra[k] for k, v in fields.items() if extra.get(k) not in (None, v)}
    if clash:
        raise SystemExit(f"{path}: already records {clash}, which differs from {fields}; not changed")
    if all(extra.get(k) == v for k, v in fields.items()):
        print(f"{path}: up to date")
        return meta["sha256"]
    meta.pop("sha256")
    extra.update(fields, checksums_added_by="scripts/add_model_checksums.py")
    meta["sha256"] = _digest({k: v for k, v in meta.items() if k != "sha256"}, tensors)

    def save(tmp: Path) -> None:
        save_file(tensors, str(tmp), metadata={META_KEY: json.dumps(meta)})
        tmp.chmod(0o644)

    atomic_save(path, save)
    config = path.parent / "config.yaml"
    if config.is_file():  # the run's config.yaml carries the same provenance
        info = yaml.safe_load(config.read_text()) or {}
        info.update(fields)
        atomic_write_text(config, yaml.safe_dump(info, sort_keys=False))
    print(f"{path}: added {', '.join(f'{k}={v[:16]}' for k, v in fields.items())}")
    return meta["sha256"]


def _build_of(recorded: str | None) -> str | None:
    """'/x/runs/build/dual/runs/dynamics' -> '/x/runs/build/dual/runs'."""
    return str(Path(recorded).parent) if recorded else None


def migrate(folder: Path) -> None:
    dyn_meta, _ = _read(folder / "dynamics" / "model.safetensors")
    clf_path, rec_path = folder / "classifier" / "model.safetensors", folder / "recovery" / "model.safetensors"
    clf_meta, _ = _read(clf_path)
    rec_meta, _ = _read(rec_path)
    if clf_meta["extra"].get("dynamics_dataset_id") != dyn_meta["dataset_id"]:
        raise SystemExit(f"{clf_path}: labelled with dynamics trained on {clf_meta['extra'].get('dynamics_dataset_id')}"
                         f", the folder's dynamics was trained on {dyn_meta['dataset_id']}: not the same model")
    builds = {_build_of(clf_meta["extra"].get("dynamics")), _build_of(rec_meta["extra"].get("dynamics")),
              _build_of(rec_meta["extra"].get("classifier"))}
    if len(builds) != 1 or None in builds:
        raise SystemExit(f"{folder}: the classifier and recovery runs name different builds {sorted(map(str, builds))}")
    clf_sha = _add(clf_path, {"dynamics_sha256": dyn_meta["sha256"]})
    _add(rec_path, {"dynamics_sha256": dyn_meta["sha256"], "classifier_sha256": clf_sha})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", nargs="*", type=Path,
                        default=[REPO / "data" / "models" / t for t in ("dragging", "dual")])
    for folder in parser.parse_args().folders:
        migrate(folder)


if __name__ == "__main__":
    main()
