import importlib.util
import os
import subprocess
import sys

import pytest

from conftest import SOURCE_DIR

EXAMPLE = SOURCE_DIR / "examples" / "python" / "calibrate_and_plot.py"


def run_example(*args, cwd):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, str(EXAMPLE), *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=120)


def test_example_prints_the_table_and_the_errors(tmp_path):
    r = run_example("--no-plot", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "fit converged" in r.stdout
    # The gyro against its reference: the L3G4200D's noise (a few mrad/s) plus the
    # reference's, far below 0.05 rad/s on every axis.
    line = next(l for l in r.stdout.splitlines() if l.startswith("gyr1: RMS error"))
    values = [float(v) for v in line.split("[")[1].split("]")[0].split()]
    assert len(values) == 3 and all(0 < v < 0.05 for v in values)


@pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None, reason="matplotlib is not installed")
def test_example_writes_the_figure(tmp_path):
    r = run_example("-o", "fig.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "fig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
