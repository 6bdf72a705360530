"""A live viewer started on a host other than loopback (0.0.0.0, ::, a LAN address) says so in one line on
stderr when its server starts; on loopback it says nothing."""

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from rope_planning.scenes import generate_scene
from rope_planning.tasks import make_task
from rope_planning.viz.meshcat_server import exposure_warning, is_loopback_host

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.2", "localhost", "::1", "::ffff:127.0.0.1"])
def test_loopback_hosts_get_no_warning(host):
    assert is_loopback_host(host) and exposure_warning("rope-planning view", host, 7000) is None


@pytest.mark.parametrize("host, shown", [("0.0.0.0", "0.0.0.0"), ("::", "[::]"), ("192.168.1.5", "192.168.1.5"),
                                         ("fe80::1", "[fe80::1]")])
def test_other_hosts_are_named_with_their_port(host, shown):
    assert exposure_warning("rope-planning view", host, 7000) == (
        f"rope-planning view: warning: the viewer listens on {shown}:7000, reachable from other machines; "
        "anyone who reaches it can see the scene")


def _view_stderr(tmp_path: Path, *extra: str) -> tuple[str, str]:
    """Run `rope-planning view --scene F` until it serves, stop it (SIGTERM); -> (its URL, its stderr)."""
    scene = tmp_path / "scene.json"
    generate_scene(make_task("dragging"), "cluttered", 0).save(scene)
    proc = subprocess.Popen([sys.executable, "-m", "rope_planning.cli.main", "view", "--scene", str(scene), *extra],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = None
    for line in proc.stdout:
        if line.startswith("live meshcat view"):
            url = line.split(": ", 1)[1].split()[0]
            break
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    if url is None:
        pytest.fail(f"view exited with {proc.returncode} before serving: {err[-2000:]}")
    return url, err


def test_view_on_every_interface_warns_once_when_the_server_starts(tmp_path):
    url, err = _view_stderr(tmp_path, "--host", "0.0.0.0")
    port = int(url.rsplit(":", 1)[1].split("/")[0])
    lines = err.splitlines()
    assert lines[0] == (f"rope-planning view: warning: the viewer listens on 0.0.0.0:{port}, reachable from other "
                        "machines; anyone who reaches it can see the scene"), err
    assert sum("warning" in line for line in lines) == 1


def test_view_on_loopback_warns_nothing(tmp_path):
    _, err = _view_stderr(tmp_path)
    assert "warning" not in err and err.splitlines() == ["rope-planning view: terminated"], err
