"""Issue #11 from the command line: Table 1 in the paper's coordinates, and more."""

import re
import subprocess
import sys

from lipgl.demo import demo_dir

DEMO = demo_dir()


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "lipgl.cli", *args], capture_output=True, text=True, timeout=300
    )


def _proportions(stdout: str) -> list[float]:
    return [float(v) / 100 for v in re.findall(r"^\s+\d+\s+[\d.]+\s+([\d.]+)%", stdout, re.M)]


def test_pca_reproduces_table_1_shape_on_demo_face_a():
    # The paper's Table 1: 60.88 + 29.25 % for the first two components (x and y patterns).
    result = run_cli("pca", str(DEMO / "face_a"))
    assert result.returncode == 0, result.stderr
    assert "measured from" in result.stdout and "(centroid)" in result.stdout
    share = _proportions(result.stdout)
    assert share[0] + share[1] >= 0.90
    assert share[0] <= 0.75 and share[1] <= 0.75
    # one option away: the image corner, where the first component eats the face's offset
    corner = _proportions(run_cli("pca", str(DEMO / "face_a"), "--origin", "corner").stdout)
    assert corner[0] > 0.95
    explicit = run_cli("pca", str(DEMO / "face_a"), "--origin", "0,0")
    assert _proportions(explicit.stdout) == corner


def test_pca_refuses_a_bad_origin():
    result = run_cli("pca", str(DEMO / "face_a"), "--origin", "middle")
    assert result.returncode == 2 and "--origin must be centroid, corner or X,Y" in result.stderr
