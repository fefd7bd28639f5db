#!/usr/bin/env python3
"""Plots of one SIL scenario: trajectory, tracking error and the inputs against the constraint.

usage: demo_plots.py DIR SCENARIO
Reads DIR/SCENARIO.csv (written by tclf-sil) and, when present, DIR/SCENARIO_boundary.csv (the
boundary of U in the (v, omega) plane, sampled by tclf-sil from the same constraint the controller
uses). Writes DIR/SCENARIO_trajectory.png, DIR/SCENARIO_error.png and DIR/SCENARIO_inputs.png.
"""
import csv
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise SystemExit(f"{path}: no rows")
    cols = {}
    for key in rows[0]:
        if key == "state":
            cols[key] = np.array([r[key] for r in rows])
        else:
            cols[key] = np.array([float(r[key]) if r[key] not in ("", "nan") else np.nan
                                  for r in rows])
    return cols


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    out_dir, name = sys.argv[1], sys.argv[2]
    d = read_csv(os.path.join(out_dir, f"{name}.csv"))
    t = d["t_s"]
    tracking = d["state"] == "TRACKING"

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(d["x_d"][tracking], d["y_d"][tracking], "k--", lw=1, label="reference $x_d$")
    ax.plot(d["x_true"], d["y_true"], "C0", lw=1.5, label="ground truth")
    ax.plot(d["x_est"], d["y_est"], "C1", lw=1, alpha=0.8, label="odometry (controller)")
    ax.plot(d["x_true"][0], d["y_true"][0], "C0o", label="start")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{name}: trajectory")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"{name}_trajectory.png"), dpi=110)
    plt.close(fig)

    e_norm = np.sqrt(d["e1"] ** 2 + d["e2"] ** 2 + d["e3"] ** 2)
    true_norm = np.sqrt((d["x_true"] - d["x_d"]) ** 2 + (d["y_true"] - d["y_d"]) ** 2 +
                        np.angle(np.exp(1j * (d["theta_true"] - d["theta_d"]))) ** 2)
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(t[tracking], e_norm[tracking], "C1", label="‖e‖ (odometry)")
    ax[0].plot(t[tracking], true_norm[tracking], "C0", label="‖e‖ (ground truth)")
    ax[0].set_yscale("log")
    ax[0].set_ylabel("‖e‖")
    ax[0].grid(True, alpha=0.3)
    ax[0].legend(fontsize=8)
    ax[0].set_title(f"{name}: tracking error")
    ax[1].plot(t[tracking], d["V"][tracking], "C2", label="V(t, e)")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("V")
    ax[1].grid(True, alpha=0.3)
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"{name}_error.png"), dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(1, 2, figsize=(12, 5))
    boundary_path = os.path.join(out_dir, f"{name}_boundary.csv")
    if os.path.exists(boundary_path):
        b = read_csv(boundary_path)
        ax[0].plot(np.append(b["v"], b["v"][0]), np.append(b["omega"], b["omega"][0]), "k-",
                   lw=1.5, label="boundary of U (G = 0)")
    sc = ax[0].scatter(d["v_cmd"], d["omega_cmd"], c=t, s=4, cmap="viridis",
                       label="commands sent (decoded from the bus)")
    fig.colorbar(sc, ax=ax[0], label="t [s]")
    ax[0].set_xlabel("v [m/s]")
    ax[0].set_ylabel("ω [rad/s]")
    ax[0].set_title(f"{name}: inputs against the constraint")
    ax[0].grid(True, alpha=0.3)
    ax[0].legend(fontsize=8, loc="best")
    ax[1].plot(t, d["G"], "C3", label="G(x, u) of the command sent")
    ax[1].axhline(0.0, color="k", lw=1)
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("G (≤ 0: inside U)")
    ax[1].grid(True, alpha=0.3)
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"{name}_inputs.png"), dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
