#!/usr/bin/env python3
"""Merges per_step.json, gbench.json and compare.json into bench.json and prints the table."""
import argparse
import json
import os
import platform
import subprocess

METHODS = ["proposed", "proposed_generic", "proposed_wheelchair_cold", "sontag",
           "norm_constrained", "scaled_sontag", "kanayama_saturated", "nmpc_ipopt"]


def machine():
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        gxx = subprocess.run(["g++", "--version"], capture_output=True, text=True).stdout
        compiler = gxx.splitlines()[0]
    except OSError:
        compiler = "unknown"
    return cpu, os.cpu_count(), compiler


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--dir", required=True)
    ap.add_argument("--build-type", default="Release")
    a = ap.parse_args()
    per_step = json.load(open(os.path.join(a.dir, "per_step.json")))["methods"]
    compare = json.load(open(os.path.join(a.dir, "compare.json")))
    gbench = {}
    gpath = os.path.join(a.dir, "gbench.json")
    if os.path.exists(gpath):
        for b in json.load(open(gpath)).get("benchmarks", []):
            gbench[b["name"]] = b.get("real_time")
    cpu, cores, compiler = machine()
    methods = {}
    base = per_step["proposed"]["ns_per_step_median"]
    for key in METHODS[:-1]:
        if key not in per_step:
            continue
        m = dict(per_step[key])
        m["ratio_to_proposed"] = m["ns_per_step_median"] / base if base > 0 else None
        m["gbench_mean_ns"] = gbench.get("BM_" + key) or gbench.get("BM_" + key + "_mean")
        methods[key] = m
    for key in ("solver_closed_form_ball", "solver_generic_ball", "solver_generic_wheelchair"):
        methods[key] = dict(per_step[key])
        methods[key]["ratio_to_proposed"] = per_step[key]["ns_per_step_median"] / base
    # With --benchmark_repetitions the aggregates are named *_mean, *_median, *_stddev, *_cv:
    # take the mean and the median, never the spread (the last entry is the coefficient of
    # variation, a fraction, not a time).
    for name, value in gbench.items():
        if name.startswith("BM_protocol"):
            row = methods.setdefault("protocol_encode_decode_e2e", {})
            if name.endswith("_median"):
                row["gbench_median_ns"] = value
            elif name.endswith("_mean") or not name.endswith(("_stddev", "_cv")):
                row["gbench_mean_ns"] = value
    nm = compare["nmpc"]
    med = max(nm["paper"]["solve_ns_median"], 0)
    methods["nmpc_ipopt"] = {
        "ns_per_step_median": med,
        "ns_per_step_p99": nm["paper"]["solve_ns_p99"],
        "ns_per_step_max": nm["paper"]["solve_ns_max"],
        "ratio_to_proposed": med / base if base > 0 else None,
        "per_scenario": nm,
        "note": "one IPOPT solve per 50 ms step (wall time, warm start)",
    }
    # The deployed-constraint rows beyond per-step: the 10^6-state stress run (stress.json) and the
    # Google Benchmark means of the closed loop and of one constraint evaluation.
    stress = None
    spath = os.path.join(a.dir, "stress.json")
    if os.path.exists(spath):
        stress = json.load(open(spath))
    gbench_extra = {}
    for name in ("BM_proposed_wheelchair_loop", "BM_wheelchair_constraint_G",
                 "BM_wheelchair_constraint_jet"):
        value = gbench.get(name) or gbench.get(name + "_mean")
        if value is not None:
            gbench_extra[name] = value
    result = {
        "machine": "%s, %d cores, %s, build %s, %s" % (cpu, cores, compiler, a.build_type,
                                                      platform.platform()),
        "machine_info": {"cpu": cpu, "cores": cores, "compiler": compiler,
                         "build_type": a.build_type},
        "quick": compare.get("quick", False),
        "methods": methods,
        "stress": stress,
        "gbench_extra": gbench_extra,
        "scenarios": compare["scenarios"],
        "nmpc_setup": compare.get("nmpc_setup"),
    }
    with open(os.path.join(a.dir, "bench.json"), "w") as f:
        json.dump(result, f, indent=2)

    print("machine: " + result["machine"])
    print("%-26s %14s %14s %14s %10s" % ("method", "median ns", "p99 ns", "max ns", "ratio"))
    for key, m in methods.items():
        if "ns_per_step_median" not in m:
            print("%-26s %14s (Google Benchmark mean %.0f ns)" % (key, "-", m["gbench_mean_ns"]))
            continue
        print("%-26s %14.0f %14.0f %14.0f %10.1f" % (key, m["ns_per_step_median"],
                                                    m["ns_per_step_p99"], m["ns_per_step_max"],
                                                    m["ratio_to_proposed"]))
    for scen, rows in compare["scenarios"].items():
        print("\nscenario %s:  %-20s %12s %14s %12s" % (scen, "method", "IAE |e|", "max G(x,u)",
                                                      "final |e|"))
        for key in METHODS:
            if key in rows:
                r = rows[key]
                print("%-19s %-20s %12.4f %14.3e %12.2e" % ("", key, r["iae_error_norm"],
                                                           r["max_constraint_value"],
                                                           r["final_error_norm"]))
    print("\nwrote " + os.path.join(a.dir, "bench.json"))


if __name__ == "__main__":
    main()
