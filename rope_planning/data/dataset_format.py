"""On-disk dataset format: `manifest.json` + npz chunks, readable with plain numpy.

    DIR/manifest.json        format, task config, generator settings, seed, MJCF, package version,
                             sim timestep, counts, per chunk {file, sha256, first, count}, and the
                             provenance (git revision, library versions) of each session that wrote it
    DIR/chunk_00000.npz      states [n, T+1, S] float32 (m), actions [n, T, A] float32 (m),
                             index [n] int64 (trajectory index), attempts [n] int64 (tries until a
                             stable trajectory), scenes [n] unicode (one scene JSON per trajectory)

npz (zip of .npy) was chosen over zarr/HDF5: each chunk is written once, whole, then renamed into
place, so a crash can never leave a half-written file that looks valid; the reader needs numpy only.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from rope_planning.atomic_files import atomic_write_bytes
from rope_planning.errors import OutputFolderError, RopePlanningError
from rope_planning.version import provenance

FORMAT_NAME = "rope_planning.dataset"
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
CHUNK_ARRAYS = ("states", "actions", "index", "attempts", "scenes")


class DatasetError(RopePlanningError):
    """A dataset directory that is missing, corrupt or inconsistent."""


class DatasetFolderError(DatasetError, OutputFolderError):
    """A dataset folder that holds another dataset than the one asked for (`path`, `remedy`)."""


class DatasetShrinkError(DatasetFolderError):
    """Collecting `want` trajectories into `path`, which holds `have` > `want` of the same dataset."""

    def __init__(self, path: str | Path, have: int, want: int):
        super().__init__(f"{path} holds a dataset of {have} trajectories; {want} would shrink it", path, "another")
        self.have, self.want = have, want


def chunk_name(chunk_id: int) -> str:
    return f"chunk_{chunk_id:05d}.npz"


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_chunk(directory: Path, chunk_id: int, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """Write one chunk atomically; returns its manifest entry."""
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: arrays[k] for k in CHUNK_ARRAYS})
    path = directory / chunk_name(chunk_id)
    atomic_write_bytes(path, buf.getvalue())
    return {"file": path.name, "sha256": hashlib.sha256(buf.getvalue()).hexdigest(),
            "first": int(arrays["index"][0]), "count": int(len(arrays["index"]))}


def read_chunk(path: Path) -> dict[str, np.ndarray]:
    """Load a chunk's arrays (no pickle); DatasetError naming the file if it is unreadable."""
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in CHUNK_ARRAYS if k not in z.files]
            if missing:
                raise DatasetError(f"{path}: chunk is missing array(s) {', '.join(missing)}")
            return {k: z[k] for k in CHUNK_ARRAYS}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise DatasetError(f"{path}: unreadable chunk ({type(e).__name__}: {e})") from None


def write_manifest(directory: Path, manifest: dict[str, Any]) -> None:
    """Write `manifest` with its `provenance`: the `rope_planning.version.provenance()` of every session
    that wrote the dataset, the one that created it first (this session's added when it is new)."""
    sessions = manifest.get("provenance")
    sessions = sessions if isinstance(sessions, list) else []
    here = provenance()
    manifest = {**manifest, "provenance": sessions if here in sessions else [*sessions, here]}
    atomic_write_bytes(directory / MANIFEST, (json.dumps(manifest, indent=1) + "\n").encode())


def read_manifest(directory: Path) -> dict[str, Any]:
    path = Path(directory) / MANIFEST
    if not Path(directory).is_dir():
        raise DatasetError(f"dataset directory not found: {directory}")
    if not path.exists():
        raise DatasetError(f"{directory}: no {MANIFEST} (not a rope_planning dataset)")
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise DatasetError(f"{path}: corrupt manifest ({e.msg} at line {e.lineno})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT_NAME:
        raise DatasetError(f"{path}: not a rope_planning dataset manifest")
    version = manifest.get("format_version", 0)
    if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= FORMAT_VERSION:
        raise DatasetError(f"{path}: format version {version!r:.20} is not one this package reads "
                           f"(1..{FORMAT_VERSION}); a newer dataset needs a newer rope_planning")
    from rope_planning.data.dataset_checks import manifest_problem

    problem = manifest_problem(manifest)
    if problem:
        raise DatasetError(f"{path}: manifest {problem}")
    return manifest


def dataset_id(manifest: dict[str, Any]) -> str:
    """A short content id: hash of the generator settings and every chunk checksum."""
    h = hashlib.sha256(json.dumps(manifest["generator"], sort_keys=True).encode())
    for entry in sorted(manifest["chunks"], key=lambda c: c["first"]):
        h.update(entry["sha256"].encode())
    return h.hexdigest()[:16]
