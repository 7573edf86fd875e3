"""The two README commands install what is missing first; the install is idempotent and quick when all is there."""

import os
import subprocess

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def make_dry_run(target):
    p = subprocess.run(["make", "-n", "-C", REPO, target], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    return [ln.strip() for ln in p.stdout.splitlines() if ln.strip() and not ln.startswith("make")]


def test_demo_and_test_run_the_install_first():
    for target in ("demo", "test"):
        cmds = make_dry_run(target)
        assert cmds[0] == "bash install.sh", (target, cmds)
        assert len(cmds) >= 2 and "install.sh" not in cmds[1]


def test_install_is_a_no_op_when_everything_is_there():
    """Run from an installed checkout, install.sh touches neither apt nor pip and says so."""
    p = subprocess.run(["bash", os.path.join(REPO, "install.sh")], capture_output=True, text=True, timeout=600,
                       env=dict(os.environ, PATH="/usr/bin:/bin:/usr/local/bin:/usr/sbin:/sbin"))
    assert p.returncode == 0, p.stdout + p.stderr
    assert "everything is installed" in p.stdout, p.stdout
    assert "installing" not in p.stdout  # neither Debian packages nor granperc were (re)installed
