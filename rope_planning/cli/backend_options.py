"""The execution-backend flags (``--workers --backend --address``, and ``--fresh-process`` where a command
offers it) of the commands that run work in parallel through `rope_planning.parallel.imap_unordered`,
read into a `BackendConfig`; the backend itself knows no CLI names."""

from __future__ import annotations

import argparse

from rope_planning.parallel import BACKENDS, BackendConfig


def add_backend_arguments(parser: argparse.ArgumentParser, default_workers: int = 1) -> None:
    """Add ``--workers --backend --address`` to a command that runs work through `imap_unordered`."""
    parser.add_argument(
        "--workers",
        type=int,
        default=default_workers,
        help=f"parallel processes (local) or tasks in flight (ray; 0 = all cluster CPUs); "
        f"default {default_workers}",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local: processes on this machine; ray: an existing Ray cluster (needs the ray extra)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster address (HOST:PORT, or 'auto': the cluster running on this machine); without it, "
        "RAY_ADDRESS, else a private Ray on this machine listening on 127.0.0.1 only",
    )


def backend_config(args: argparse.Namespace) -> BackendConfig:
    """The `BackendConfig` the flags of `add_backend_arguments` (and ``--fresh-process``, if the command
    has it) ask for; a private Ray cluster keeps its files in the command's ``--out`` folder."""
    out = getattr(args, "out", None)
    return BackendConfig(workers=args.workers, backend=args.backend, address=args.address,
                         fresh_process=bool(getattr(args, "fresh_process", False)),
                         run_dir=None if out is None else str(out))
