import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _single_thread_torch():
    try:
        import torch
    except ImportError:  # pragma: no cover
        yield
        return
    torch.set_num_threads(1)
    yield


@pytest.fixture(scope="session")
def collected(tmp_path_factory):
    """collected(task, kind, trajectories, steps, seed) -> the `Dataset` that `rope-planning collect`
    writes for those settings (collect_dataset into a session directory, once per setting; each call
    loads it afresh)."""
    from rope_planning.data import CollectConfig, collect_dataset, load_dataset
    from rope_planning.tasks import make_task

    directories = {}

    def collect(task: str, kind: str, trajectories: int, steps: int, seed: int):
        key = (task, kind, trajectories, steps, seed)
        if key not in directories:
            out = tmp_path_factory.mktemp(f"{task}-{kind}-{trajectories}x{steps}-seed{seed}")
            collect_dataset(make_task(task), CollectConfig(kind, trajectories, steps, seed=seed), out, progress=False)
            directories[key] = out
        return load_dataset(directories[key])

    return collect
