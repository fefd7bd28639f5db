#!/usr/bin/python3
"""Figures 2 and 3 of the paper (Sec. 6.4) from the output of tclf-reproduce-paper.

usage: paper_figures.py DIR
reads  DIR/metrics.json and DIR/<controller>.csv (t,e1,e2,e3,u1,u2,u_norm,e_norm,V,mu)
writes DIR/fig2_proposed.png   (a) tracking error, (b) trajectory, (c) control input
       DIR/fig3_comparison.png (a) trajectories, (b) norm of the error, (c) norm of the input
Only python3, numpy and matplotlib (Agg backend).
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

CONTROLLERS = [
    # key, label, colour, line style
    ("proposed", "proposed (64)", "tab:red", "-"),
    ("sontag", "Sontag-type (10)", "tab:blue", "--"),
    ("norm_constrained", "norm-constrained (103)", "tab:green", "-."),
    ("scaled_sontag", "Sontag scaled into U", "tab:gray", ":"),
]


def load(directory):
    with open(os.path.join(directory, "metrics.json"), encoding="utf-8") as f:
        metrics = json.load(f)
    runs = {}
    for key, *_ in CONTROLLERS:
        path = os.path.join(directory, key + ".csv")
        if os.path.exists(path):
            runs[key] = np.genfromtxt(path, delimiter=",", names=True)
    if not runs:
        raise SystemExit(f"paper_figures.py: no <controller>.csv in {directory}")
    return metrics, runs


def e0_label(setup):
    """e(0) from metrics.json, with multiples of pi/3 written as such."""
    def entry(v):
        for k in (-3, -2, -1, 1, 2, 3):
            if abs(v - k * np.pi / 3.0) < 1e-12:
                return {1: r"\pi/3", -1: r"-\pi/3", 2: r"2\pi/3", -2: r"-2\pi/3",
                        3: r"\pi", -3: r"-\pi"}[k]
        return f"{v:g}"
    return "$e(0) = (" + ", ".join(entry(v) for v in setup["e0"]) + ")$"


def positions(run, setup):
    """x = e + x_d with the circle (99): x_d = (r sin wt, -r cos wt, wt)."""
    r, w, t = setup["radius"], setup["omega"], run["t"]
    return run["e1"] + r * np.sin(w * t), run["e2"] - r * np.cos(w * t)


def reference_circle(ax, setup):
    s = np.linspace(0.0, 2.0 * np.pi, 400)
    r = setup["radius"]
    ax.plot(r * np.sin(s), -r * np.cos(s), color="black", lw=1.0, ls="--", label="reference $x_d$")


def figure2(metrics, runs, out):
    setup, run = metrics["setup"], runs["proposed"]
    t = run["t"]
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    ax = axes[0]
    ax.plot(t, run["e1"], label="$e_1$")
    ax.plot(t, run["e2"], label="$e_2$")
    ax.plot(t, run["e3"], label="$e_3$")
    ax.axhline(0.0, color="black", lw=0.6)
    ax.set(title="(a) tracking error", xlabel="t [s]", ylabel="e [m, m, rad]")
    ax.legend()

    ax = axes[1]
    reference_circle(ax, setup)
    x1, x2 = positions(run, setup)
    ax.plot(x1, x2, color="tab:red", label="robot $x$")
    ax.plot(x1[0], x2[0], "o", color="tab:red", label="x(0)")
    ax.plot(0.0, -setup["radius"], "s", color="black", label="$x_d(0)$")
    ax.set(title="(b) trajectory", xlabel="$x_1$ [m]", ylabel="$x_2$ [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper left", fontsize=8)

    ax = axes[2]
    ax.plot(t, run["u1"], label="$u_1$ [m/s]")
    ax.plot(t, run["u2"], label="$u_2$ [rad/s]")
    ax.plot(t, run["u_norm"], color="tab:red", lw=1.0, label=r"$\|u\|$")
    ax.axhline(setup["beta"], color="black", ls="--", lw=1.0, label=rf"$\beta$ = {setup['beta']:g}")
    ax.set(title="(c) control input", xlabel="t [s]", ylabel="u")
    ax.legend(fontsize=8)
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 2 reproduced: proposed controller (64), circle (99), "
                 + e0_label(setup) + rf", $\beta = {setup['beta']:g}$")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def figure3(metrics, runs, out):
    setup = metrics["setup"]
    fig, axes = plt.subplots(1, 3, figsize=(17, 5.0))
    ax = axes[0]
    reference_circle(ax, setup)
    for key, label, colour, style in CONTROLLERS:
        if key in runs:
            x1, x2 = positions(runs[key], setup)
            ax.plot(x1, x2, color=colour, ls=style, label=label)
    ax.set(title="(a) trajectory", xlabel="$x_1$ [m]", ylabel="$x_2$ [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper left", fontsize=8)

    ax = axes[1]
    inset = ax.inset_axes([0.42, 0.42, 0.55, 0.53])
    for key, label, colour, style in CONTROLLERS:
        if key in runs:
            m = metrics["controllers"].get(key, {})
            iae = m.get("iae_error_norm", float("nan"))
            ax.plot(runs[key]["t"], runs[key]["e_norm"], color=colour, ls=style,
                    label=f"{label}, IAE {iae:.2f}")
            inset.semilogy(runs[key]["t"], runs[key]["e_norm"], color=colour, ls=style)
    inset.set_title("log scale", fontsize=8)
    inset.tick_params(labelsize=7)
    inset.grid(alpha=0.3)
    ax.set(title=r"(b) norm of the tracking error $\|e\|$", xlabel="t [s]", ylabel=r"$\|e\|$")
    ax.legend(loc="lower right", bbox_to_anchor=(1.0, 0.06), fontsize=7)

    ax = axes[2]
    zoom = ax.inset_axes([0.42, 0.56, 0.55, 0.38])
    for key, label, colour, style in CONTROLLERS:
        if key in runs:
            run = runs[key]
            ax.plot(run["t"], run["u_norm"], color=colour, ls=style, label=label)
            early = run["t"] <= 3.0
            zoom.plot(run["t"][early], run["u_norm"][early], color=colour, ls=style)
    for a in (ax, zoom):
        a.axhline(setup["beta"], color="black", lw=1.0, ls="--")
    ax.text(0.99 * setup["T"], setup["beta"] - 0.15, rf"$\beta$ = {setup['beta']:g}", ha="right", va="top")
    zoom.set_title("enlarged: first 3 s", fontsize=8)
    zoom.tick_params(labelsize=7)
    zoom.grid(alpha=0.3)
    ax.set(title=r"(c) norm of the control input $\|u\|$", xlabel="t [s]", ylabel=r"$\|u\|$")
    top = max(float(np.max(r["u_norm"])) for r in runs.values())
    ax.set_ylim(0.0, max(top, setup["beta"]) * 1.6)
    ax.legend(loc="upper left", fontsize=7)
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle("Fig. 3 reproduced: comparison of the tracking controllers, " + e0_label(setup))
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv):
    if len(argv) != 2:
        raise SystemExit("usage: paper_figures.py DIR")
    directory = argv[1]
    metrics, runs = load(directory)
    fig2 = os.path.join(directory, "fig2_proposed.png")
    fig3 = os.path.join(directory, "fig3_comparison.png")
    if "proposed" in runs:
        figure2(metrics, runs, fig2)
        figure3(metrics, runs, fig3)
        print(f"wrote {fig2} and {fig3}")
    else:  # Fig. 2 is the proposed controller's
        figure3(metrics, runs, fig3)
        print(f"wrote {fig3} (no proposed.csv, so no {fig2})")


if __name__ == "__main__":
    main(sys.argv)
