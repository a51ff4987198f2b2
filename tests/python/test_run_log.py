import math

import numpy as np
import pytest

import gimbalcal as gc


def test_read_sample_log_columns_and_meta(data_dir):
    log = gc.read_run_log(data_dir / "sample_run.csv")
    assert log.rows == 20
    assert log.meta["format"] == "gimbal-log/1"
    assert log.meta["rate_hz"] == "250"
    assert log.sensors() == ["acc1", "acc2", "gyr1", "gyr2", "comp"]
    for name, col in log.columns.items():
        assert col.dtype == np.float64 and col.shape == (20,), name
    # Values as the file's text has them: the first data row, field by field.
    lines = [l for l in (data_dir / "sample_run.csv").read_text().splitlines() if l and not l.startswith("#")]
    header, first = lines[0].split(","), lines[1].split(",")
    for name, text in zip(header, first):
        if name in ("x_angle_meas", "y_angle_meas"):
            continue  # unwrapped by the reader
        want = float(text) if text.strip() else math.nan
        got = log.columns[name][0]
        assert (math.isnan(want) and math.isnan(got)) or got == want, name
    gyr = log.sensor("gyr1")
    assert gyr.shape == (20, 3)
    assert np.array_equal(gyr[:, 2], log.columns["gyr1_z"])


def test_columns_are_views_of_the_reader_arrays(data_dir):
    log = gc.read_run_log(data_dir / "sample_run.csv")
    t = log.columns["t"]
    assert not t.flags.owndata and t.base is not None


def test_write_read_round_trip_is_exact(tmp_path, simulated):
    first = tmp_path / "a.csv"
    gc.write_run_log(first, simulated.log)
    back = gc.read_run_log(first, unwrap_angles=False)  # the generator writes wrapped angles
    assert list(back.columns) == list(simulated.log.columns)
    for name, col in simulated.log.columns.items():
        want = np.array([gc._core.round_for_log(name, v) for v in col[:2000]])
        np.testing.assert_array_equal(back.columns[name][:2000], want, err_msg=name)
    second = tmp_path / "b.csv"
    back.write(second)
    assert second.read_text() == first.read_text()
    assert back.to_csv() == first.read_text()


def test_built_log_round_trip_with_nan_meta_and_comments(tmp_path):
    log = gc.RunLog({"t": [0.0, 0.004, 0.008], "x_angle_meas": [1.0, float("nan"), 3.0],
                     "y_angle_meas": [0, 0, 0], "gyr1_x": [1, 2, 3], "gyr1_y": [4, 5, 6], "gyr1_z": [7, 8, 9]},
                    meta={"rate_hz": "250", "note": "built in Python"},
                    row_comments=[gc.LogComment(2, "gap", "reconnect")])
    p = tmp_path / "built.csv"
    gc.write_run_log(p, log)
    back = gc.read_run_log(p)
    assert back.meta == {"format": "gimbal-log/1", "rate_hz": "250", "note": "built in Python"}
    assert back.row_comments == [gc.LogComment(2, "gap", "reconnect")]
    assert math.isnan(back.columns["x_angle_meas"][1])
    np.testing.assert_array_equal(back.sensor("gyr1"), [[1, 4, 7], [2, 5, 8], [3, 6, 9]])


def test_parse_error_names_file_line_and_field(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("# format: gimbal-log/1\nt,x_angle_meas,y_angle_meas,gyr1_x,gyr1_y,gyr1_z\n"
                 "0.0,1,2,3,4,5\n0.004,abc,2,3,4,5\n")
    with pytest.raises(gc.ParseError) as e:
        gc.read_run_log(p)
    assert str(e.value) == f'{p}:4: column 2 (x_angle_meas): expected a number, got "abc"'
    assert e.value.file == str(p) and e.value.line == 4 and e.value.code == "parse_error"
    assert isinstance(e.value, gc.FileError) and isinstance(e.value, gc.Error)


def test_missing_file_is_a_file_error(tmp_path):
    p = tmp_path / "none.csv"
    with pytest.raises(gc.FileIOError) as e:
        gc.read_run_log(p)
    assert str(e.value) == f"{p}: cannot open: No such file or directory"
    assert e.value.file == str(p) and e.value.line == 0


def test_required_columns_and_inf(tmp_path, data_dir):
    with pytest.raises(gc.ParseError) as e:
        gc.read_run_log(data_dir / "sample_run.csv", required_columns=["no_such"])
    assert "no_such" in str(e.value) and e.value.line > 0
    log = gc.RunLog({"t": [0.0, float("inf")]})
    with pytest.raises(gc.InvalidDataError):
        gc.write_run_log(tmp_path / "inf.csv", log)
    with pytest.raises(ValueError):
        gc.write_run_log(tmp_path / "len.csv", gc.RunLog({"t": [0.0, 1.0], "x_angle_meas": [1.0]}))
