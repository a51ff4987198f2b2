import json
import math
import subprocess

import numpy as np
import pytest

import gimbalcal as gc
from conftest import tool


def test_noise_recovers_white_noise_density():
    # White noise of density N at f_s: sigma per sample = N*sqrt(f_s).
    n_density, rate = 0.01, 200.0
    samples = np.column_stack([gc.synthetic_noise(white=n_density, rate_hz=rate, n=200_000, seed=s) for s in (1, 2, 3)])
    assert samples.std() == pytest.approx(n_density * math.sqrt(rate), rel=0.01)
    res = gc.noise(samples, rate, sensor="gyr1", unit="rad/s")
    assert res.sensor == "gyr1" and res.samples == 200_000
    for axis in res.axes:
        w = axis.terms.white
        assert w.ci95_low <= n_density <= w.ci95_high
        assert w.value == pytest.approx(n_density, rel=0.05)
        curve = axis.curve
        assert curve.tau_s.shape == curve.adev.shape == curve.rel_err.shape
        # ADEV of white noise: N / sqrt(tau), within 4 sigma of the estimator's error where
        # the record holds >= 1000 clusters (the long-tau points are few and correlated).
        short = curve.tau_s <= 1.0
        ratio = curve.adev[short] / (n_density / np.sqrt(curve.tau_s[short]))
        assert np.all(np.abs(ratio - 1) <= 4 * curve.rel_err[short])
    block = json.loads(res.json(with_curves=False))
    assert block["unit"] == "rad/s"
    np.testing.assert_array_equal(block["noise_density"]["value"], [a.terms.white.value for a in res.axes])
    with pytest.raises(ValueError):
        gc.noise(samples, rate, points_per_decade=0)


def test_allan_deviation_of_one_axis():
    x = gc.synthetic_noise(white=0.02, rate_hz=100.0, n=50_000, seed=4)
    c = gc.allan_deviation(x, 100.0)
    k = 0
    assert c.adev[k] == pytest.approx(0.02 / math.sqrt(c.tau_s[k]), rel=3 * c.rel_err[k])
    t = gc.fit_noise_terms(c)
    assert t.white.value == pytest.approx(0.02, rel=0.05)


def test_magnetometer_on_a_simulated_run(simulated):
    r = gc.fit_magnetometer(simulated.log)
    assert r.summary.usable and r.calibration.unit == "normalised"
    assert np.linalg.norm(r.field_base) == pytest.approx(1.0, abs=1e-12)
    # The generator's field (20, 0, -44) uT: its direction.
    want = np.array([20.0, 0.0, -44.0]) / np.linalg.norm([20.0, 0.0, -44.0])
    assert np.degrees(np.arccos(np.clip(r.field_base @ want, -1, 1))) < 0.5
    r_ut = gc.fit_magnetometer(simulated.log, field_uT=48.33)
    assert r_ut.calibration.unit == "uT" and np.linalg.norm(r_ut.field_base) == pytest.approx(48.33)


def test_export_matches_imucal_fit_export(tmp_path, data_dir):
    cal_path = data_dir / "sample_calibration.json"
    cal = gc.load_calibration(cal_path)
    for target in ("kalibr", "px4", "csv"):
        cli = subprocess.run([tool("imucal-fit"), "export", str(cal_path), "--to", target], check=True,
                             capture_output=True, text=True)
        res = gc.export(cal, to=target)
        assert res.text == cli.stdout, target
        assert isinstance(res.not_representable, list)
    with pytest.raises(ValueError, match="unknown export target 'vicon'"):
        gc.export(cal, to="vicon")


def test_static_calibration_errors_are_invalid_data():
    t = np.arange(100) / 100.0
    acc = np.tile([0.0, 0.0, 8192.0], (100, 1))
    with pytest.raises(gc.InvalidDataError):
        gc.static_calibration((t, acc, None))
    with pytest.raises(ValueError):
        gc.static_calibration((t, acc, None), gravity_m_s2=-1.0)


def test_encoder_table_from_a_constant_rate_run(tmp_path):
    run = gc.simulate(schedule=[(40.0, 90.0, 0.0)], encoder_error_deg=0.5, mag=False)
    log = run.log
    est = gc.estimate_lut(log["t"], log["x_angle_meas"], estimator="fourier", harmonics=4)
    first = est.harmonics[0]
    assert first.order == 1
    # realistic_encoder(0.5): a once-per-revolution error of 0.5 deg peak.
    assert first.amplitude_deg == pytest.approx(0.5, abs=0.02)
    lut = est.lut
    assert lut.counts_per_rev == 4096 and lut.correction_counts.shape == (4096,)
    assert not lut.correction_counts.flags.writeable
    p = tmp_path / "lut.csv"
    gc.write_lut_csv(p, lut)
    back = gc.read_lut_csv(p)
    assert np.array_equal(back.correction_counts, lut.correction_counts) and back.crc16() == lut.crc16()
    assert gc.format_lut_csv(back) == p.read_text()
    header = gc.format_lut_c_header(lut, symbol="encoder_lut_x")
    assert "ENCODER_LUT_X_SIZE 4096" in header
    corrected = gc.apply_lut_to_angles(log["x_angle_meas"][:100], lut)
    np.testing.assert_array_equal(corrected, lut.correct_deg(log["x_angle_meas"][:100]))


def static_poses(rng, g=9.80665, rate=100.0):
    """A hand-placed IMU: 10 s initial rest, then 17 poses of 3 s with 1 s moves between.
    Accelerometer truth upper-triangular (the static fit's gauge), MPU-6050 scale g/8192."""
    M = np.array([[1.01, 0.004, -0.003], [0, 0.99, 0.006], [0, 0, 1.02]]) * (g / 8192)
    b = np.array([0.12, -0.08, 0.2])
    dirs = rng.normal(size=(18, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    dirs[0] = [0, 0, 1]
    seg = [np.tile(g * dirs[0], (int(10 * rate), 1))]
    for a, c in zip(dirs[:-1], dirs[1:]):
        s = np.linspace(0, 1, int(rate))[:, None]
        v = (1 - s) * a + s * c + 0.3 * np.sin(np.pi * s) * rng.normal(size=3)
        v /= np.linalg.norm(v, axis=1)[:, None]
        seg.append(g * v + 2.0 * np.sin(3 * np.pi * s) * rng.normal(size=3))
        seg.append(np.tile(g * c, (int(3 * rate), 1)))
    f = np.vstack(seg)
    sigma = 0.02  # m/s^2 per sample
    raw = np.linalg.solve(M, (f - b).T).T + rng.normal(scale=sigma / (g / 8192), size=f.shape)
    return np.arange(len(raw)) / rate, raw, M, b


def test_static_calibration_recovers_an_accelerometer():
    t, raw, M, b = static_poses(np.random.default_rng(11))
    cal = gc.static_calibration((t, raw, None))
    s = cal.summary
    assert s.usable and s.poses == 18 and not s.gyro_fitted
    acc = cal.sensors["acc1"]
    # Pose means of 300 samples: 0.02/sqrt(300) = 1.2e-3 m/s^2, ~1.2e-4 of g; the bounds
    # are ~8 times that.
    scale = 9.80665 / 8192
    assert np.max(np.abs(acc.matrix - M)) / scale < 1e-3
    assert np.max(np.abs(acc.offset - b)) < 5e-3
    assert cal.gravity_m_s2 == 9.80665


def test_static_calibration_from_a_table_file(tmp_path):
    t, raw, M, _ = static_poses(np.random.default_rng(12))
    p = tmp_path / "poses.txt"
    np.savetxt(p, np.column_stack([t, raw]), header="t ax ay az", comments="# ")
    cal = gc.static_calibration(p, columns=[0, 1, 2, 3])
    assert np.max(np.abs(cal.sensors["acc1"].matrix - M)) / (9.80665 / 8192) < 1e-3
