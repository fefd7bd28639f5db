#!/usr/bin/env python3
"""Slice plots of W from DIR/slices.csv and DIR/region.json: the W boundary (V̄ = α_max) and the
samples where the Definition 4 condition fails."""
import csv
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main(out_dir):
    alpha = json.load(open(os.path.join(out_dir, "region.json")))["alpha_max"]
    rows = list(csv.DictReader(open(os.path.join(out_dir, "slices.csv"))))
    for name, ylabel in (("e1e2", "e2 [m]"), ("e1e3", "e3 [rad]")):
        pts = [r for r in rows if r["slice"] == name]
        a = np.array([float(r["a"]) for r in pts])
        b = np.array([float(r["b"]) for r in pts])
        v = np.array([float(r["v_bar"]) for r in pts])
        bad = np.array([r["violated"] == "1" for r in pts])
        n = int(round(np.sqrt(len(pts))))
        fig, ax = plt.subplots(figsize=(5.5, 5))
        ax.contourf(a.reshape(n, n), b.reshape(n, n), v.reshape(n, n) < alpha, levels=[0.5, 1.5],
                    colors=["#cfe8cf"])
        ax.contour(a.reshape(n, n), b.reshape(n, n), v.reshape(n, n), levels=[alpha],
                   colors=["green"])
        if bad.any():
            ax.scatter(a[bad], b[bad], s=4, c="red", label="condition of Def. 4 fails")
            ax.legend(loc="upper right")
        ax.set_xlabel("e1 [m]")
        ax.set_ylabel(ylabel)
        ax.set_title("W slice %s (alpha_max = %.4g)" % (name, alpha))
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "W_%s.png" % name), dpi=110)
        plt.close(fig)


if __name__ == "__main__":
    main(sys.argv[1])
