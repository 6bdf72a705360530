"""The CLI's wording of errors from the layers below: they state facts (which folder, what
conflicts) and what would resolve them; here that becomes one line naming the flag to change."""

from __future__ import annotations

from rope_planning.errors import OutputFolderError, RopePlanningError

OUT_ADVICE = {  # OutputFolderError.remedy -> advice, after "; "
    "new": "use a new --out",
    "same_or_new": "use the same settings to resume, or a new --out",
    "another": "choose another --out",
    "another_or_delete": "choose another --out or delete it",
    "empty_or_overwrite": "choose an empty --out or pass --overwrite",
    "another_or_overwrite": "choose another --out or pass --overwrite",
}


def cli_message(e: RopePlanningError) -> str:
    """The line the CLI prints for `e`: its message, with the flag advice where one resolves it."""
    from rope_planning.data.dataset_format import DatasetShrinkError
    from rope_planning.learning.run_paths import DependencyRunError
    from rope_planning.models.devices import NoCudaError

    if isinstance(e, DatasetShrinkError):
        return (f"{e.path} holds a dataset of {e.have} trajectories; --trajectories {e.want} would shrink it "
                "(choose another --out)")
    if isinstance(e, OutputFolderError):
        if e.remedy == "directory":
            return f"--out {e}"
        return f"{e}; {OUT_ADVICE[e.remedy]}"
    if isinstance(e, DependencyRunError):
        return f"{e}: pass --{e.name} RUN"
    if isinstance(e, NoCudaError):
        return f"{e}; use --device cpu"
    return str(e)
