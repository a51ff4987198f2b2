#!/usr/bin/env python3
"""Fit a run log, print the parameter table, plot the gyro's reference against its
calibrated signal.

  PYTHONPATH=build/python /usr/bin/python3 examples/python/calibrate_and_plot.py [RUN.csv] [-o FIG.png]

Without RUN.csv a 60 s synthetic run of a known IMU is fitted (and the errors against
its truth printed). The figure needs matplotlib; --no-plot skips it.
"""

import argparse
import sys

import numpy as np

import gimbalcal as gc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log", nargs="?", help="run log (gimbal-log/1 CSV); default: a synthetic run")
    ap.add_argument("-o", "--output", default="calibrate_and_plot.png", help="figure file (PNG, SVG, PDF)")
    ap.add_argument("--sensor", default="gyr1", help="sensor to plot (gyr1, gyr2, acc1, acc2)")
    ap.add_argument("--no-plot", action="store_true", help="print only")
    args = ap.parse_args()

    truth = None
    if args.log:
        log = gc.read_gimbal_run(args.log)
    else:
        log, truth = gc.simulate(duration_s=60, encoder_error_deg=0.15)
    try:
        cal = gc.fit([log])
    except gc.FitNotUsableError as e:
        print(f"calibrate_and_plot: {e}", file=sys.stderr)
        return 3
    print(cal.summary.brief())
    print(cal.summary.table())
    if truth is not None:
        print(gc.truth_comparison_table(cal, truth))

    # The calibrated signals (SI, frame S) next to the gimbal's reference, as imucal-fit apply.
    applied = gc.apply_calibration(cal, log, sensors=[args.sensor])
    unit = "rad_s" if args.sensor.startswith("gyr") else "m_s2"
    t = applied["t"]
    calibrated = np.column_stack([applied[f"{args.sensor}_{a}_{unit}"] for a in "xyz"])
    reference = np.column_stack([applied[f"{args.sensor}_ref_{a}_{unit}"] for a in "xyz"])
    err = calibrated - reference
    rms = np.sqrt(np.nanmean(err**2, axis=0))
    print(f"{args.sensor}: RMS error against the reference per axis {np.array2string(rms, precision=6)} "
          f"{unit.replace('_', '/')}")
    if args.no_plot:
        return 0
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("calibrate_and_plot: matplotlib is not installed; no figure (--no-plot to skip)", file=sys.stderr)
        return 0
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(10, 7))
    for i, (ax, name) in enumerate(zip(axes, "xyz")):
        ax.plot(t, reference[:, i], label="reference", linewidth=1.0)
        ax.plot(t, calibrated[:, i], label="calibrated", linewidth=0.6, alpha=0.8)
        ax.set_ylabel(f"{args.sensor} {name} [{unit.replace('_', '/')}]")
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(args.output, dpi=120)
    print(f"calibrate_and_plot: wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
