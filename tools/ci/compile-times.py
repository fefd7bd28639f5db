#!/usr/bin/env python3
"""Compile every translation unit of a build tree again and print how long each took, slowest
first: where the build's time goes. Objects go to a scratch folder; the tree is not touched.

  tools/ci/compile-times.py build/ci              2 compilers at a time (the CI machine's cores)
  tools/ci/compile-times.py build/ci -j1 -n 20    one at a time, the 20 slowest
  tools/ci/compile-times.py build/ci --drop -fsanitize=undefined   the same without a flag

Needs compile_commands.json (every preset sets CMAKE_EXPORT_COMPILE_COMMANDS) and a built tree
(precompiled headers).
"""
import argparse
import json
import shlex
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("build", type=Path)
    p.add_argument("-j", "--jobs", type=int, default=2)
    p.add_argument("-n", "--top", type=int, default=30, help="how many of the slowest to list")
    p.add_argument("--drop", action="append", default=[], metavar="PREFIX",
                   help="leave out the compiler arguments that start with PREFIX")
    args = p.parse_args()
    entries = json.loads((args.build / "compile_commands.json").read_text())
    top = Path(__file__).resolve().parents[2]

    with tempfile.TemporaryDirectory() as scratch:
        def compile_one(item):
            index, entry = item
            argv = [a for a in shlex.split(entry["command"])
                    if not any(a.startswith(d) for d in args.drop)]
            argv[argv.index("-o") + 1] = f"{scratch}/{index}.o"
            start = time.monotonic()
            done = subprocess.run(argv, cwd=entry["directory"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, check=False)
            return time.monotonic() - start, done.returncode, entry["file"]

        start = time.monotonic()
        with ThreadPoolExecutor(args.jobs) as pool:
            results = sorted(pool.map(compile_one, enumerate(entries)), reverse=True)
        wall = time.monotonic() - start

    by_folder: dict[str, float] = {}
    for seconds, _, file in results:
        folder = Path(file).resolve().relative_to(top).parts[0] if file.startswith(str(top)) else "?"
        by_folder[folder] = by_folder.get(folder, 0.0) + seconds
    total = sum(r[0] for r in results)
    print(f"{len(results)} files, {total:.0f} s of compiler time, {wall:.0f} s wall at -j{args.jobs}")
    print("by top-level folder: " + ", ".join(
        f"{k} {v:.0f} s" for k, v in sorted(by_folder.items(), key=lambda kv: -kv[1])))
    for seconds, rc, file in results[: args.top]:
        print(f"{seconds:7.1f} s  {'' if rc == 0 else f'(exit {rc}) '}{file}")
    return 1 if any(r[1] != 0 for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
