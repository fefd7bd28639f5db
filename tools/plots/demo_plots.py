#!/usr/bin/env python3
"""Plots of one SIL scenario: trajectory, tracking error and the inputs against the constraint.

usage: demo_plots.py DIR SCENARIO [CONFIG]
Reads DIR/SCENARIO.csv (written by tclf-sil) and, when present, DIR/SCENARIO_boundary.csv (the
boundary of U in the (v, omega) plane, sampled by tclf-sil from the same constraint the controller
uses). Writes DIR/SCENARIO_trajectory.png, DIR/SCENARIO_error.png and DIR/SCENARIO_inputs.png.
With run-time reference requests (DIR/SCENARIO_requests.csv and SCENARIO_reference.csv, from
[[sil.request]] in CONFIG, docs/sil-scenarios.md) also DIR/SCENARIO_map.png: the legs requested
and tracked, the refused requests, the chair, and the speed against the answers over time.
"""
import csv
import os
import sys
import tomllib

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
        if key in ("state", "last_refusal"):
            cols[key] = np.array([r[key] for r in rows])
        else:
            cols[key] = np.array([float(r[key]) if r[key] not in ("", "nan") else np.nan
                                  for r in rows])
    return cols


def read_answers(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def requested_points(config):
    """The points of each [[sil.request]] by sequence number, as the SIL numbers them."""
    if not config:
        return {}
    with open(config, "rb") as f:
        requests = tomllib.load(f).get("sil", {}).get("request", [])
    points, sequence = {}, 1
    for r in requests:
        sequence = r.get("sequence", sequence)
        p = np.array(r.get("points", []), dtype=float)
        if p.size:
            points[sequence] = p[:, -2:] if r.get("kind") == "path" else p[:, 1:3]
        sequence += 1
    return points


def map_panel(ax, d, ref, answers, points):
    """The map: each reference as tracked (by id), the points asked for, refusals, the chair."""
    ids = ref["active_id"]
    for k, i in enumerate(dict.fromkeys(ids)):
        on = (ids == i) & (ref["state"] != "IDLE")
        label = "config [trajectory]" if i == 0 else f"leg id {int(i)} (tracked $x_d$)"
        ax.plot(ref["x_d"][on], ref["y_d"][on], color=f"C{k}", lw=4, alpha=0.35, label=label)
    for a in answers:
        p = points.get(int(a["sequence"]))
        if p is None:
            continue
        if a["accepted"] == "1":
            ax.plot(p[:, 0], p[:, 1], "k.", ms=5)
        else:
            ax.plot(p[:, 0], p[:, 1], "rx--", lw=1, ms=7,
                    label=f"refused #{a['sequence']}: {a['reason']}")
    ax.plot([], [], "k.", ms=5, label="points requested")
    ax.plot(d["x_true"], d["y_true"], "k", lw=1.2, label="chair (ground truth)")
    t = d["t_s"]
    for a in answers:
        i = min(np.searchsorted(t, float(a["at_s"])), len(t) - 1)
        marker = "v" if a["mode"] == "cancel" else ("o" if a["accepted"] == "1" else "X")
        color = "C3" if a["accepted"] != "1" else "k"
        ax.plot(d["x_true"][i], d["y_true"][i], marker, color=color, ms=8, mfc="none")
        ax.annotate(f"#{a['sequence']} {a['mode']}", (d["x_true"][i], d["y_true"][i]),
                    textcoords="offset points", xytext=(6, -10), fontsize=7, color=color)
    ax.plot(d["x_true"][-1], d["y_true"][-1], "ks", ms=7, label="at rest")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (map)")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center", fontsize=7)


def plot_requests(out_dir, name, config):
    answers = read_answers(os.path.join(out_dir, f"{name}_requests.csv"))
    ref = read_csv(os.path.join(out_dir, f"{name}_reference.csv"))
    d = read_csv(os.path.join(out_dir, f"{name}.csv"))
    fig, ax = plt.subplots(1, 2, figsize=(13, 6), gridspec_kw={"width_ratios": [1, 1.3]})
    map_panel(ax[0], d, ref, answers, requested_points(config))
    ax[0].set_title(f"{name}: the map, the legs, the answers and the chair")
    t = d["t_s"]
    ax[1].plot(t, d["v_cmd"], "C0", lw=1, label="v sent [m/s]")
    ids = ax[1].twinx()
    ids.plot(ref["t_s"], ref["active_id"], "C2", drawstyle="steps-post", lw=1.2)
    ids.set_ylabel("active reference id (0: config [trajectory])", color="C2")
    ids.set_yticks(sorted(set(int(i) for i in ref["active_id"])))
    for a in answers:
        ok = a["accepted"] == "1"
        ax[1].axvline(float(a["at_s"]), color="k" if ok else "C3", ls=":" if ok else "--", lw=1)
        ax[1].annotate(f"#{a['sequence']} {a['mode']}: {a['reason']}", (float(a["at_s"]), 0.02),
                       rotation=90, fontsize=7, color="k" if ok else "C3",
                       xytext=(2, 0), textcoords="offset points")
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("v sent [m/s]", color="C0")
    ax[1].set_ylim(bottom=0.0)
    ax[1].grid(True, alpha=0.3)
    ax[1].set_title("speed sent, the active reference and the answers")
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"{name}_map.png"), dpi=110)
    plt.close(fig)


def main():
    if len(sys.argv) not in (3, 4):
        raise SystemExit(__doc__)
    out_dir, name = sys.argv[1], sys.argv[2]
    if os.path.exists(os.path.join(out_dir, f"{name}_requests.csv")):
        plot_requests(out_dir, name, sys.argv[3] if len(sys.argv) == 4 else None)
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
