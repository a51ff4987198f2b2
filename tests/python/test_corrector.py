import os
import subprocess

import numpy as np
import pytest

import gimbalcal as gc


def reference_tool() -> str:
    path = os.environ.get("GIMBALCAL_CORRECTOR_REFERENCE", "")
    if not path or not os.path.exists(path):
        pytest.skip("python-corrector-reference not built (set GIMBALCAL_CORRECTOR_REFERENCE)")
    return path


def raw_samples(n: int) -> np.ndarray:
    rng = np.random.default_rng(7)
    raw = rng.integers(-32768, 32768, size=(n, 3)).astype(np.float64)
    raw[::7] += rng.uniform(-0.5, 0.5, size=raw[::7].shape)  # non-integer rows too
    return raw


@pytest.mark.parametrize("sensor", ["gyr1", "acc1"])
def test_apply_1e6_matches_cpp_corrector_bit_for_bit(tmp_path, data_dir, sensor):
    cal_path = data_dir / "sample_calibration.json"
    raw = raw_samples(1_000_000)
    raw.tofile(tmp_path / "in.bin")
    subprocess.run([reference_tool(), str(cal_path), sensor, str(tmp_path / "in.bin"), str(tmp_path / "out.bin")],
                   check=True)
    want = np.fromfile(tmp_path / "out.bin", dtype=np.float64).reshape(-1, 3)
    got = gc.Corrector(gc.load_calibration(cal_path)).apply(sensor, raw)
    assert got.shape == (1_000_000, 3) and got.dtype == np.float64
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))


def test_temperature_and_g_sensitivity_terms_match_cpp(tmp_path):
    # The generator's truth carries a degree-1 temperature model and a g-sensitivity.
    truth = gc.simulate(duration_s=10, gsens_deg_s_g=0.1, temperature_coefficients=True).truth
    cal_path = tmp_path / "truth.json"
    truth.save(cal_path)
    corr = gc.Corrector.load(cal_path)
    assert corr.has_temperature_model("gyr1") and corr.has_g_sensitivity("gyr1")
    n = 100_000
    raw = raw_samples(n)
    rng = np.random.default_rng(3)
    temps = rng.uniform(10.0, 45.0, size=n)
    force = rng.normal(scale=9.81, size=(n, 3))
    for name, a in (("in", raw), ("temp", temps), ("force", force)):
        a.tofile(tmp_path / f"{name}.bin")
    subprocess.run([reference_tool(), str(cal_path), "gyr1"] +
                   [str(tmp_path / f"{f}.bin") for f in ("in", "out", "temp", "force")], check=True)
    want = np.fromfile(tmp_path / "out.bin", dtype=np.float64).reshape(-1, 3)
    got = corr.apply("gyr1", raw, temperature_c=temps, specific_force=force)
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    # The terms change the result by their physical size: G·f for |f| ~ 17 m/s^2 and
    # 0.1 deg/s/g is ~ 3e-3 rad/s; the temperature offsets 0.03 deg/s/degC over +-20 degC.
    plain = corr.apply("gyr1", raw)
    assert 1e-4 < np.max(np.abs(got - plain)) < 0.5
    with pytest.raises(ValueError, match="gyr1 has a temperature model: give temperature_c"):
        corr.apply("gyr1", raw, specific_force=force)
    one = corr.apply("gyr1", raw, temperature_c=25.0)
    assert np.array_equal(one, corr.apply("gyr1", raw, temperature_c=np.full(n, 25.0)))


def test_apply_is_m_raw_plus_b_for_any_layout(data_dir):
    cal = gc.load_calibration(data_dir / "sample_calibration.json")
    s = cal.sensors["acc1"]
    raw = raw_samples(1000)
    corr = gc.Corrector(cal)
    want = raw @ s.matrix.T + s.offset
    np.testing.assert_allclose(corr.apply("acc1", raw), want, rtol=1e-15, atol=1e-12)
    contiguous = corr.apply("acc1", raw)
    assert np.array_equal(corr.apply("acc1", np.asfortranarray(raw)), contiguous)
    assert np.array_equal(corr.apply("acc1", np.ascontiguousarray(raw[:, ::-1])[:, ::-1]), contiguous)
    assert np.array_equal(corr.apply("acc1", raw.astype(np.int32)), corr.apply("acc1", np.trunc(raw)))
    one = corr.apply("acc1", raw[0])
    assert one.shape == (3,) and np.array_equal(one, contiguous[0])
    assert corr.unit("acc1") == "m/s^2"


def test_unknown_and_absent_sensors(data_dir):
    cal = gc.load_calibration(data_dir / "sample_calibration.json")
    missing = next(n for n in ["acc1", "acc2", "gyr1", "gyr2", "comp"] if n not in cal.sensors)
    corr = gc.Corrector(cal)
    with pytest.raises(gc.InvalidDataError) as e:
        corr.apply("foo", [1.0, 2.0, 3.0])
    assert str(e.value) == 'unknown sensor "foo" (known: acc1, acc2, gyr1, gyr2, comp)'
    assert not corr.has(missing)
    assert np.all(np.isnan(corr.apply(missing, np.zeros((4, 3)))))
    with pytest.raises(ValueError, match="N x 3"):
        corr.apply("gyr1", np.zeros((4, 2)))
