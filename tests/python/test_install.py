import os
import subprocess
import sys

import pytest


def test_cmake_install_gives_an_importable_package(tmp_path):
    build = os.environ.get("GIMBALCAL_PYTHON_BUILD_DIR", "")
    if not build:
        pytest.skip("GIMBALCAL_PYTHON_BUILD_DIR not set (ctest sets it)")
    subprocess.run(["cmake", "--install", build, "--prefix", str(tmp_path)], check=True, capture_output=True)
    site = tmp_path / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}"
    pkgs = [p for p in site.iterdir() if p.name in ("dist-packages", "site-packages")]
    assert len(pkgs) == 1
    for name in ("__init__.py", "__init__.pyi", "py.typed", "_errors.py", "_run_log.py"):
        assert (pkgs[0] / "gimbalcal" / name).is_file(), name
    env = dict(os.environ, PYTHONPATH=str(pkgs[0]))
    r = subprocess.run([sys.executable, "-c", "import gimbalcal; print(gimbalcal.__file__); "
                        "print(gimbalcal.simulate(duration_s=10).log.rows)"],
                       env=env, capture_output=True, text=True, cwd=tmp_path, check=True)
    path, rows = r.stdout.split()
    assert path.startswith(str(pkgs[0])) and rows == "2500"
