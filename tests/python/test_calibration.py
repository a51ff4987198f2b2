import json

import numpy as np
import pytest

import gimbalcal as gc


def test_load_save_round_trip_is_identical_text(tmp_path, data_dir):
    cal = gc.load_calibration(data_dir / "sample_calibration.json")
    p = tmp_path / "cal.json"
    cal.save(p)
    assert p.read_text() == cal.to_json()
    again = gc.load_calibration(p)
    assert again.to_json() == cal.to_json()
    assert set(again.sensors) == set(cal.sensors)


def test_sensor_fields_are_numpy_and_writable_views(data_dir):
    cal = gc.load_calibration(data_dir / "sample_calibration.json")
    s = cal.sensors["gyr1"]
    raw = json.loads((data_dir / "sample_calibration.json").read_text())["sensors"]["gyr1"]
    np.testing.assert_array_equal(s.matrix, np.array(raw["matrix"]))
    np.testing.assert_array_equal(s.offset, np.array(raw["offset"]))
    assert s.kind == "gyro" and s.unit == "rad/s"
    s.matrix[0, 0] = 2.5e-4
    s.offset[:] = [1.0, 2.0, 3.0]
    out = json.loads(cal.to_json())["sensors"]["gyr1"]
    assert out["matrix"][0][0] == 2.5e-4 and out["offset"] == [1.0, 2.0, 3.0]


def test_fit_result_exposes_stddev_warnings_unidentified(simulated_fit):
    s = simulated_fit.sensors["gyr1"]
    assert s.stddev["matrix"].shape == (3, 3) and np.all(s.stddev["matrix"] > 0)
    assert isinstance(s.warnings, list) and isinstance(s.unidentified, list)


def test_invalid_json_is_a_parse_error_with_position():
    with pytest.raises(gc.ParseError) as e:
        gc.parse_calibration('{"format": 1,', "x.json")
    assert str(e.value) == ("x.json:1:14: invalid JSON: syntax error while parsing object key - unexpected end "
                            "of input; expected string literal")
    assert (e.value.file, e.value.line, e.value.column) == ("x.json", 1, 14)


def test_wrong_format_tag_is_refused(tmp_path, data_dir):
    text = (data_dir / "sample_calibration.json").read_text().replace("imucal-calibration/1", "imucal-calibration/2")
    with pytest.raises(gc.Error) as e:
        gc.parse_calibration(text, "v2.json")
    assert e.value.file == "v2.json" and "imucal-calibration/2" in str(e.value)
