"""The run log (docs/spec/log-format.md) as NumPy columns."""

from __future__ import annotations

import json
import os
from typing import Iterable, NamedTuple

import numpy as np

from . import _core


class LogComment(NamedTuple):
    """A ``# key: value`` line between data rows: it precedes row ``row`` (0-based)."""

    row: int
    key: str
    value: str


def _sensor_columns() -> dict[str, tuple[str, str, str]]:
    return {name: cols for name, _kind, cols, _part in _core.known_sensors()}


class RunLog:
    """A recorded run: ``columns`` (name -> 1-D float64 array, in the log's own units:
    deg, deg/s, raw counts, ...; NaN for an empty field), ``meta`` (the ``# key: value``
    metadata, in file order) and ``row_comments``.

    Columns read by :func:`read_run_log` are views of the C++ reader's own arrays (no copy).
    """

    def __init__(self, columns: dict[str, np.ndarray] | None = None, meta: dict[str, str] | None = None,
                 row_comments: Iterable[LogComment] | None = None) -> None:
        self.columns: dict[str, np.ndarray] = {}
        for name, values in (columns or {}).items():
            self.columns[name] = np.asarray(values, dtype=np.float64)
        self.meta: dict[str, str] = dict(meta or {})
        self.row_comments: list[LogComment] = [LogComment(*c) for c in (row_comments or [])]
        self.recording_end = "unknown"
        self.warnings: list[str] = []
        self.notes: list[str] = []

    @classmethod
    def _from_native(cls, names, arrays, meta, comments, recording_end, report):
        log = cls.__new__(cls)
        log.columns = dict(zip(names, arrays))
        log.meta = {}
        for k, v in meta:
            log.meta.setdefault(k, v)
        log.row_comments = [LogComment(*c) for c in comments]
        log.recording_end = recording_end
        log.warnings = list(report["warnings"]) if report else []
        log.notes = list(report["notes"]) if report else []
        return log

    @property
    def rows(self) -> int:
        """Number of data rows."""
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __len__(self) -> int:
        return self.rows

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def has_sensor(self, sensor: str) -> bool:
        """Whether all three columns of a known sensor (acc1, acc2, gyr1, gyr2, comp) are present."""
        cols = _sensor_columns().get(sensor)
        return cols is not None and all(c in self.columns for c in cols)

    def sensors(self) -> list[str]:
        """The known sensors present, in the library's order."""
        return [name for name in _sensor_columns() if self.has_sensor(name)]

    def sensor(self, sensor: str) -> np.ndarray:
        """The sensor's raw samples as an N x 3 float64 array (counts; a copy)."""
        cols = _sensor_columns().get(sensor)
        if cols is None:
            raise KeyError(f"unknown sensor {sensor!r} (expected one of {', '.join(_sensor_columns())})")
        missing = [c for c in cols if c not in self.columns]
        if missing:
            raise KeyError(f"{sensor}: the log has no column {', '.join(missing)}")
        return np.column_stack([self.columns[c] for c in cols])

    def set_sensor(self, sensor: str, values: np.ndarray) -> None:
        """Sets the sensor's three columns from an N x 3 array."""
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != 3:
            raise ValueError(f"{sensor}: expected an N x 3 array")
        for i, c in enumerate(_sensor_columns()[sensor]):
            self.columns[c] = np.ascontiguousarray(values[:, i])

    def write(self, path: str | os.PathLike) -> None:
        """Writes the log as gimbal-log/1 CSV (same as :func:`write_run_log`)."""
        write_run_log(path, self)

    def to_csv(self) -> str:
        """The gimbal-log/1 CSV text."""
        return _core.format_run_log(self)

    def __repr__(self) -> str:
        return f"<RunLog {self.rows} rows, {len(self.columns)} columns, sensors {' '.join(self.sensors())}>"


def read_run_log(path: str | os.PathLike, *, unwrap_angles: bool = True, required_columns: Iterable[str] = (),
                 require_increasing_time: bool = False, column_map: str = "") -> RunLog:
    """Reads a run log (gimbal-log/1 CSV, spreadsheet CSV or a Matlab ``.m`` log).

    Options as ``imucal::ReadLogOptions``; ``column_map`` is imucal-fit's ``--map`` text
    (``"t=time_ms*0.001,acc1_x=ax"``). Raises :class:`gimbalcal.ParseError` naming file and
    line, :class:`gimbalcal.FileError` when the file cannot be read.
    """
    return _core.read_run_log(os.fspath(path), unwrap_angles, list(required_columns), require_increasing_time,
                              column_map)


def parse_run_log(text: str, name: str = "<string>", **options) -> RunLog:
    """As :func:`read_run_log`, from text in memory; ``name`` is used in messages."""
    return _core.parse_run_log(text, name, options.get("unwrap_angles", True),
                               list(options.get("required_columns", ())),
                               options.get("require_increasing_time", False), options.get("column_map", ""))


def write_run_log(path: str | os.PathLike, log: RunLog) -> None:
    """Writes ``log`` as gimbal-log/1 CSV, each standard column at its resolution."""
    _core.write_run_log(os.fspath(path), log)


def _json_value(text: str):
    """A JSON field of a calibration as Python objects, numeric lists as NumPy arrays."""
    return _arrays(json.loads(text))


def _arrays(v):
    if isinstance(v, dict):
        return {k: _arrays(x) for k, x in v.items()}
    if isinstance(v, list):
        if v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            return np.array(v, dtype=np.float64)
        if v and all(isinstance(x, list) and x and all(isinstance(y, (int, float)) for y in x) for x in v):
            try:
                return np.array(v, dtype=np.float64)
            except ValueError:
                pass
        return [_arrays(x) for x in v]
    return v
