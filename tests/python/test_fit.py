import subprocess

import numpy as np
import pytest

import gimbalcal as gc
from conftest import tool


def test_same_fit_as_imucal_fit_gives_identical_json(tmp_path, synth_run):
    log_path, _ = synth_run
    out = tmp_path / "x.json"
    subprocess.run([tool("imucal-fit"), str(log_path), "-o", str(out), "-q"], check=True, capture_output=True)
    # imucal-fit adds the time base of each log (record_time_bases) and nothing volatile:
    # the texts must be equal as they are.
    assert gc.fit([gc.read_run_log(log_path)]).to_json() == out.read_text()
    assert gc.fit(log_path).to_json() == out.read_text()


def test_same_options_as_imucal_fit_flags(tmp_path, synth_run):
    log_path, _ = synth_run
    out = tmp_path / "y.json"
    subprocess.run([tool("imucal-fit"), str(log_path), "-o", str(out), "-q", "--no-tilt", "--loss", "huber",
                    "--encoder-harmonics", "0", "--sensors", "gyr1,acc1"], check=True, capture_output=True)
    cal = gc.fit([log_path], fit_base_tilt=False, loss="huber", encoder_harmonics=0, sensors=["gyr1", "acc1"])
    assert cal.to_json() == out.read_text()


def test_fit_recovers_the_truth_within_its_stddev(simulated, simulated_fit):
    # Each matrix and offset element within 6 of its own 1-sigma (the fit's sandwich covariance).
    for name in ("gyr1", "gyr2", "acc1", "acc2"):
        est, truth = simulated_fit.sensors[name], simulated.truth.sensors[name]
        sd = est.stddev
        assert np.all(np.abs(est.matrix - truth.matrix) <= 6 * sd["matrix"]), name
        assert np.all(np.abs(est.offset - truth.offset) <= 6 * sd["offset"]), name
    np.testing.assert_allclose(simulated_fit.base_tilt_rad, [1.5e-3, -0.8e-3], atol=2e-4)
    s = simulated_fit.summary
    assert s.usable and s.termination == "converged" and s.logs == 1
    assert "scale" in s.table()


def test_options_validation_messages():
    run = gc.simulate(duration_s=10)
    cases = {
        "gravity must be a positive number (m/s^2)": dict(gravity_m_s2=-1.0),
        "time_offset_bound_s must be in [0, 1] s": dict(time_offset_bound_s=2.0),
        "time_offset_s must lie within the bound time_offset_bound_s": dict(time_offset_s=0.5),
        "unknown sensor 'gyr9' (expected acc1, acc2, gyr1, gyr2 or comp)": dict(sensors=["gyr9"]),
        "max_iterations must be >= 1": dict(max_iterations=0),
        "encoder self-calibration needs the reference rates from the encoder (rate_source encoder)":
            dict(encoder_harmonics=3, reference={"rate_source": "servo"}),
    }
    for message, options in cases.items():
        with pytest.raises(ValueError) as e:
            gc.fit([run.log], **options)
        assert str(e.value) == message
    with pytest.raises(ValueError, match="model must be affine, seed1, seed2 or best, got 'cubic'"):
        gc.fit([run.log], model="cubic")
    with pytest.raises(TypeError, match="fit\\(\\) got an unexpected keyword argument 'gravity'"):
        gc.fit([run.log], gravity=9.81)
    with pytest.raises(TypeError, match="terms\\(\\) got an unexpected keyword argument 'temp'"):
        gc.fit([run.log], terms={"temp": True})


def test_defaults_are_the_cpp_defaults():
    d = gc.fit_defaults()
    assert d["gravity_m_s2"] == 9.80665 and d["model"] == "affine" and d["loss"] == "none"
    assert d["time_offset_bound_s"] == 0.02 and d["correlation_block_s"] == 0.5 and d["max_iterations"] == 40
    assert d["reference"]["differentiator"]["rate_window_s"] == 0.1 and d["encoder_harmonics"] == "auto"


def test_not_usable_fit_raises_with_summary(simulated):
    with pytest.raises(gc.FitNotUsableError) as e:
        gc.fit([simulated.log], max_iterations=1)
    assert str(e.value).startswith("the fit is not usable (max_iterations): ")
    assert e.value.summary.termination == "max_iterations" and not e.value.summary.usable


def test_log_without_sensors_is_invalid_data(tmp_path):
    p = tmp_path / "nosensor.csv"
    gc.write_run_log(p, gc.RunLog({"t": [0.0, 0.004], "x_angle_meas": [0, 0], "y_angle_meas": [0, 0]}))
    with pytest.raises(gc.InvalidDataError) as e:
        gc.fit(p)
    assert str(e.value) == (f"{p}: no sensor columns in the header (expected e.g. gyr1_x, gyr1_y, gyr1_z or "
                            "acc1_x, acc1_y, acc1_z; log-format.md)")
    assert e.value.file == str(p) and isinstance(e.value, gc.FileError)


def test_log_callback_gets_diagnostics():
    # A forced encoder self-calibration on a run that turns each axis only part of a
    # revolution: the fit warns, through the callback too.
    lines = []
    cal = gc.fit([gc.simulate(duration_s=10).log], log=lines.append, sensors=["gyr1"], encoder_harmonics=16)
    assert lines == cal.summary.warnings
    assert lines[0].startswith("encoder x: the run covers only ")


def test_validate_matches_imucal_fit_validate(tmp_path, synth_run):
    log_path, _ = synth_run
    cal_path = tmp_path / "c.json"
    gc.fit(log_path).save(cal_path)
    cli = subprocess.run([tool("imucal-fit"), "validate", str(cal_path), str(log_path)], check=True,
                         capture_output=True, text=True)
    header, table = cli.stdout.split("\n", 1)
    assert header == f"validation run {log_path}: calibrated minus reference"
    summary = gc.validate_calibration(gc.load_calibration(cal_path), log_path)
    assert summary.table() == table
    # The gyro errors are the L3G4200D's noise and the reference's: well below 0.05 rad/s.
    assert all(0 < v < 0.05 for v in summary.errors["gyr1"]["rms"])


def test_an_exception_in_the_log_callable_is_raised_after_the_fit():
    def boom(line):
        raise RuntimeError("from the callback: " + line[:10])

    with pytest.raises(RuntimeError, match="from the callback: encoder x"):
        gc.fit([gc.simulate(duration_s=10).log], log=boom, sensors=["gyr1"], encoder_harmonics=16)
