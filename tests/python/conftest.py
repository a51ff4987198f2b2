"""Fixtures of the gimbalcal tests. ctest (python.pytest) sets PYTHONPATH to the built
package and GIMBALCAL_BIN_DIR to the tools; tests that need a tool skip without it."""

import os
import pathlib
import shutil
import subprocess

import pytest

import gimbalcal as gc

SOURCE_DIR = pathlib.Path(__file__).resolve().parents[2]
DATA_DIR = pathlib.Path(os.environ.get("GIMBALCAL_TEST_DATA_DIR", SOURCE_DIR / "tests" / "data"))


def tool(name: str) -> str:
    bin_dir = os.environ.get("GIMBALCAL_BIN_DIR", "")
    path = os.path.join(bin_dir, name) if bin_dir else shutil.which(name)
    if not path or not os.path.exists(path):
        pytest.skip(f"{name} not built (set GIMBALCAL_BIN_DIR)")
    return path


@pytest.fixture(scope="session")
def data_dir() -> pathlib.Path:
    return DATA_DIR


@pytest.fixture(scope="session")
def synth_run(tmp_path_factory):
    """A 30 s synthetic run written by imucal-synth, and its truth."""
    d = tmp_path_factory.mktemp("synth")
    log, truth = d / "run.csv", d / "truth.json"
    subprocess.run([tool("imucal-synth"), "-o", str(log), "--truth-out", str(truth), "--duration-s", "30",
                    "--seed", "3"], check=True, capture_output=True)
    return log, truth


@pytest.fixture(scope="session")
def simulated():
    """A 30 s run of the library's generator (no tools needed)."""
    return gc.simulate(duration_s=30, seed=5, base_tilt_rad=[1.5e-3, -0.8e-3], encoder_error_deg=0.15)


@pytest.fixture(scope="session")
def simulated_fit(simulated):
    return gc.fit([simulated.log])
