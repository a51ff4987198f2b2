#!/usr/bin/env python3
"""Speed of the Python package against the C++ it wraps (not a test; prints medians).

  PYTHONPATH=build/python /usr/bin/python3 bench/python_bench.py [--repeats N]

- Corrector.apply on 1e6 x 3 raw samples (the issue's budget: <= 20 ms).
- read_run_log of a 10-minute 250 Hz log with every standard column (the log of
  bench/run_log_bench.cpp: same columns and resolutions), against the C++ reader alone
  (imucal::read_run_log on the same file in the same process, no conversion): the ratio
  is the price of the binding (budget: <= 1.10). The two are timed in turn, repeat by repeat.
"""

import argparse
import os
import statistics
import tempfile
import time

import numpy as np

import gimbalcal as gc


def median_s(fn, repeats):
    fn()  # warm-up: page cache, first-touch of the output
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def ten_minute_log():
    rate, rows = 250.0, 10 * 60 * 250
    rng = np.random.default_rng(42)
    r = np.arange(rows)
    t = np.round((r / rate + 1e-4 * rng.standard_normal(rows)) * 1e6) / 1e6
    cols = {"t": t}
    for axis, w in (("x", 30.0 * np.sin(0.05 * t)), ("y", np.full(rows, 45.0))):
        ang = np.cumsum(w / rate)
        cols[f"{axis}_control_mode"] = np.full(rows, 2.0)
        cols[f"{axis}_w_ref"] = np.round(w, 2)
        cols[f"{axis}_angle_ref"] = np.round(np.fmod(ang, 360.0), 2)
        cols[f"{axis}_w_meas"] = np.round(w + 0.05 * rng.standard_normal(rows), 3)
        cols[f"{axis}_angle_meas"] = np.fmod(np.round(ang / 360.0 * 4096.0), 4096.0) * 360.0 / 4096.0
        cols[f"{axis}_current"] = np.round(0.3 + 0.02 * rng.standard_normal(rows), 3)
        cols[f"{axis}_pwm"] = np.round(400 + 20 * rng.standard_normal(rows))
    for s in ("acc1", "acc2", "gyr1", "gyr2", "comp"):
        for a in ("x", "y", "z"):
            cols[f"{s}_{a}"] = np.round(2000 * rng.standard_normal(rows))
    cols["imu_data_index"] = np.floor(r * 0.8)
    cols["temp_l3g4200d"] = np.full(rows, 31.0)
    cols["temp_mpu6050"] = np.round(32.5 + 0.01 * rng.standard_normal(rows), 2)
    cols["imu_sent_data_set_num"] = r.astype(np.float64)
    cols["abs_p_temp"] = np.round(29.8 + 0.01 * rng.standard_normal(rows), 2)
    cols["diff_p_temp"] = np.round(30.1 + 0.01 * rng.standard_normal(rows), 2)
    cols["abs_p"] = np.round(101325 + 3 * rng.standard_normal(rows), 1)
    cols["diff_p"] = np.round(0.4 * rng.standard_normal(rows), 2)
    order = gc.standard_columns()
    return gc.RunLog({name: cols[name] for name in order if name in cols},
                     meta={"rate_hz": "250", "device": "serial:/dev/ttyUSB0@115200"})


def medians_interleaved(fns, repeats):
    """Medians of several functions timed in turn, so that load from other processes on a
    shared machine falls on all of them alike."""
    for fn in fns:
        fn()
    times = [[] for _ in fns]
    for _ in range(repeats):
        for fn, ts in zip(fns, times):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return [statistics.median(ts) for ts in times]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()

    run = gc.simulate(duration_s=10)
    corr = gc.Corrector(run.truth)
    raw = np.random.default_rng(1).integers(-32768, 32768, size=(1_000_000, 3)).astype(np.float64)
    t_apply = median_s(lambda: corr.apply("gyr1", raw), args.repeats)
    print(f"Corrector.apply 1e6 x 3:           median {t_apply * 1e3:7.2f} ms over {args.repeats} repeats")

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "ten_minutes.csv")
        gc.write_run_log(path, ten_minute_log())
        size_mb = os.path.getsize(path) / 1e6
        t_cpp, t_py = medians_interleaved([lambda: gc._core._read_run_log_only(path), lambda: gc.read_run_log(path)],
                                          args.repeats)
    print(f"read_run_log 10 min ({size_mb:.1f} MB), C++ reader: median {t_cpp * 1e3:7.1f} ms")
    print(f"read_run_log 10 min, gimbalcal:      median {t_py * 1e3:7.1f} ms")
    print(f"ratio gimbalcal / C++: {t_py / t_cpp:.3f}")


if __name__ == "__main__":
    main()
