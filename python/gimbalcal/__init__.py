"""gimbalcal: calibrate an IMU on a 2-axis gimbal, from Python.

NumPy in and out, SI units, the names of the C++ library (libimucal)::

    import gimbalcal as gc
    log = gc.read_run_log("run.csv")             # columns: dict of 1-D float arrays
    cal = gc.fit([log])                           # imucal-fit's defaults; keywords as FitOptions
    print(cal.summary.table())                    # the parameter table with 1 sigma
    cal.save("cal.json")
    w = gc.Corrector(cal).apply("gyr1", log.sensor("gyr1"))   # N x 3, rad/s in frame S

Errors of the library are raised as :class:`Error` subclasses (:class:`FileError` with
``file`` and ``line``, :class:`ParseError`, :class:`InvalidDataError`, ...); invalid
options as ``ValueError`` with the library's message.
"""

from __future__ import annotations

import os
from typing import Iterable, NamedTuple, Sequence, Union

import numpy as np

from . import _core, _errors
from ._errors import (Error, FileError, FileIOError, FitNotUsableError, InvalidDataError, ParseError,
                      UnsupportedError)
from ._run_log import LogComment, RunLog, parse_run_log, read_run_log, write_run_log

Calibration = _core.Calibration
SensorCalibration = _core.SensorCalibration
Corrector = _core.Corrector
FitSummary = _core.FitSummary
ExportResult = _core.ExportResult
EncoderLut = _core.EncoderLut
EncoderLutEstimate = _core.EncoderLutEstimate
HarmonicEstimate = _core.HarmonicEstimate
NoiseCharacterisation = _core.NoiseCharacterisation
AllanCurve = _core.AllanCurve
MagFitResult = _core.MagFitResult
ValidationSummary = _core.ValidationSummary

load_calibration = _core.load_calibration
parse_calibration = _core.parse_calibration
truth_comparison_table = _core.truth_comparison_table
export = _core.export
parse_export = _core.parse_export
allan_deviation = _core.allan_deviation
fit_noise_terms = _core.fit_noise_terms
synthetic_noise = _core.synthetic_noise
standard_columns = _core.standard_columns
format_lut_csv = _core.format_lut_csv
format_lut_c_header = _core.format_lut_c_header
estimate_lut = _core.estimate_lut
apply_lut_to_angles = _core.apply_lut_to_angles
datasheet_gyro_scale_rad_s = _core.datasheet_gyro_scale_rad_s

__version__ = "0.1.0"

PathLike = Union[str, os.PathLike]
LogLike = Union[RunLog, PathLike]


def _path(p: PathLike) -> str:
    return os.fspath(p)


def read_gimbal_run(path: PathLike) -> RunLog:
    """Reads a run log as ``imucal-fit`` does: ``t``, ``x_angle_meas`` and ``y_angle_meas``
    required, ``t`` strictly increasing, at least one sensor."""
    log = read_run_log(path, required_columns=("t", "x_angle_meas", "y_angle_meas"), require_increasing_time=True)
    if not log.sensors():
        message = ("no sensor columns in the header (expected e.g. gyr1_x, gyr1_y, gyr1_z or acc1_x, acc1_y, "
                   "acc1_z; log-format.md)")
        raise _errors._from_native("invalid_data", message, _path(path), 0, 0, f"{_path(path)}: {message}")
    return log


def _logs(logs: LogLike | Iterable[LogLike]) -> list[RunLog]:
    if isinstance(logs, (RunLog, str, os.PathLike)):
        logs = [logs]
    return [l if isinstance(l, RunLog) else read_gimbal_run(l) for l in logs]


def fit(logs: LogLike | Iterable[LogLike], **options) -> Calibration:
    """Fits every gyroscope and accelerometer (and the magnetometer ``comp``) of one or
    several run logs of the same IMU, as ``imucal-fit LOG... -o CAL.json`` does.

    ``logs``: :class:`RunLog` objects or paths. ``options``: the members of
    ``imucal::FitOptions`` with its defaults (:func:`fit_defaults` lists them), nested
    ``reference={...}`` and ``terms={...}`` as in C++; ``model`` and ``loss`` as text,
    ``encoder_harmonics`` ``"auto"`` or 0..16, ``log`` a callable for diagnostics.
    Invalid options raise ``ValueError`` with ``FitOptions::validate()``'s message.

    Returns the :class:`Calibration` (``summary`` holds the :class:`FitSummary`); raises
    :class:`FitNotUsableError` (with ``summary``) when the fit did not converge.
    """
    return _core.fit(_logs(logs), **options)


def fit_defaults() -> dict:
    """The keyword options of :func:`fit` with their C++ defaults."""
    return _core.fit_defaults()


class SyntheticRun(NamedTuple):
    """A synthetic run: the log as gimbal-ctl would record it, and the true parameters."""

    log: RunLog
    truth: Calibration


def simulate(**options) -> SyntheticRun:
    """A synthetic run of a known IMU on a simulated gimbal (imucal::generate_synthetic_run).

    Options: the members of ``imucal::SyntheticOptions`` (``rate_hz`` 250, ``schedule`` as
    (duration_s, outer_deg_s, inner_deg_s) tuples or ``duration_s`` for the multi-rate
    profile of that length (90 s), ``base_tilt_rad``, ``seed`` 1, ...) and imucal-synth's
    ``truth_seed`` (default ``seed``), ``encoder_error_deg`` (0: perfect encoders),
    ``time_offset_s``, ``mag`` (True), ``gsens_deg_s_g``, ``size_effect_m``,
    ``temperature_coefficients``.
    """
    log, truth = _core.simulate(**options)
    return SyntheticRun(log, truth)


def static_calibration(source, **options) -> Calibration:
    """Accelerometer and gyroscope from static poses placed by hand (no gimbal).

    ``source``: a :class:`RunLog` or run-log path (sensors ``accel_name``/``gyro_name``,
    default acc1/gyr1), a numeric table's path (``columns`` t,x,y,z[,x,y,z] 0-based,
    ``time_scale_s``), or a tuple ``(t_s, accel_counts, gyro_counts or None)``. Other
    options: the members of ``imucal::StaticCalibrationOptions`` (``detector={...}``).
    Returns the :class:`Calibration`; ``summary`` is the StaticCalibrationSummary.
    """
    columns = options.pop("columns", None)
    time_scale_s = options.pop("time_scale_s", 1.0)
    accel = options.get("accel_name", "acc1")
    gyro = options.get("gyro_name", "gyr1")
    if isinstance(source, tuple):
        t_s, acc = source[0], source[1]
        gyr = source[2] if len(source) > 2 else None
    else:
        if not isinstance(source, RunLog):
            p = _path(source)
            with open(p, "rb") as f:
                head = f.readline()
            if p.endswith(".m") or head.startswith(b"# format: gimbal-log/"):
                source = read_run_log(p)
        if isinstance(source, RunLog):
            has_gyro = source.has_sensor(gyro)
            t_s, acc, gyr = _core._imu_series_from_log(source, accel, gyro if has_gyro else "")
        else:
            t_s, acc, gyr = _core._read_imu_table(_path(source), columns, time_scale_s)
    return _core._static_calibration(np.asarray(t_s, dtype=np.float64), acc, gyr, **options)


def noise(samples, rate_hz: float, *, sensor: str = "", unit: str = "counts", **options) -> NoiseCharacterisation:
    """Allan deviation per axis of a static N x 3 recording at ``rate_hz`` and the fitted
    noise terms Q, N, B, K with 95 % intervals. ``samples`` may also be a :class:`RunLog`
    with ``sensor`` naming its sensor (raw counts). Options: ``imucal::AllanOptions``."""
    if isinstance(samples, RunLog):
        samples = samples.sensor(sensor)
    return _core.noise(np.asarray(samples, dtype=np.float64), rate_hz, sensor, unit, **options)


def fit_magnetometer(log: LogLike, **options) -> MagFitResult:
    """Magnetometer on the gimbal (hard/soft iron, alignment, field vector), closed form.
    Options: ``imucal::MagFitOptions`` (``field_uT`` None: normalised)."""
    if not isinstance(log, RunLog):
        log = read_run_log(log)
    return _core.fit_magnetometer(log, **options)


def validate_calibration(calibration: Calibration, log: LogLike, **options):
    """Mean absolute and RMS error of the calibrated signals against the gimbal's reference
    on a run, as ``imucal-fit validate`` (options: ``imucal::ValidationOptions``)."""
    if not isinstance(log, RunLog):
        log = read_gimbal_run(log)
    return _core.validate_calibration(calibration, log, **options)


def apply_calibration(calibration: Calibration, log: LogLike, **options) -> RunLog:
    """The run with the calibrated signals in SI next to their references, as ``imucal-fit
    apply``: columns ``t``, ``x/y_angle_meas``, ``<s>_{x,y,z}_<unit>`` and
    ``<s>_ref_{x,y,z}_<unit>`` (unit ``rad_s`` or ``m_s2``)."""
    if not isinstance(log, RunLog):
        log = read_gimbal_run(log)
    return _core.apply_calibration(calibration, log, **options)


def read_lut_csv(path: PathLike, expected_counts_per_rev: int = 4096) -> EncoderLut:
    """Reads an encoder table (encoder-lut/1 CSV)."""
    return _core.read_lut_csv(_path(path), expected_counts_per_rev)


def write_lut_csv(path: PathLike, lut: EncoderLut) -> None:
    """Writes an encoder table as encoder-lut/1 CSV."""
    _core.write_lut_csv(_path(path), lut)


def read_lut_c_header(path: PathLike) -> EncoderLut:
    """Reads a C header written by :func:`format_lut_c_header` (size and CRC checked)."""
    return _core.read_lut_c_header(_path(path))


def write_matlab(path: PathLike, log: RunLog) -> None:
    """Writes the run as a Matlab/Octave script."""
    _core.write_matlab(_path(path), log)


__all__ = [
    "Error", "FileError", "FileIOError", "ParseError", "InvalidDataError", "UnsupportedError", "FitNotUsableError",
    "RunLog", "LogComment", "read_run_log", "parse_run_log", "write_run_log", "write_matlab", "read_gimbal_run",
    "standard_columns", "Calibration", "SensorCalibration", "load_calibration", "parse_calibration",
    "truth_comparison_table", "Corrector", "fit", "fit_defaults", "FitSummary", "simulate", "SyntheticRun",
    "static_calibration", "noise", "allan_deviation", "fit_noise_terms", "synthetic_noise", "NoiseCharacterisation",
    "AllanCurve", "fit_magnetometer", "MagFitResult", "validate_calibration", "apply_calibration",
    "ValidationSummary", "export", "parse_export", "ExportResult", "EncoderLut",
    "EncoderLutEstimate", "HarmonicEstimate", "read_lut_csv", "write_lut_csv", "format_lut_csv",
    "read_lut_c_header", "format_lut_c_header", "estimate_lut", "apply_lut_to_angles", "datasheet_gyro_scale_rad_s",
]
