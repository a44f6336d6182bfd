"""Fixed cost of the command line: compile, cache, end-to-end wall time of whole commands.

Each command runs in its own process, as a user types it, with a fresh persistent
compilation cache (``BIPEDJAX_CACHE_DIR`` set to a new temporary folder): first with the cache
empty, then again (``--warm-repeats`` times, the median reported) with the cache the first call
filled ("warm"), then with the cache off.

* ``train``: ``bipedjax train --algo ede --runs 1 --generations 2000``;
* ``reproduce``: ``bipedjax reproduce`` (the ``make run`` job, full size).

Targets of the "Trust and fixed cost" issue: a second identical ``train`` at most 4 s end to
end; ``make run`` at most 25 s with an empty cache and 15 s with a warm one. Prints a table and
writes JSON (default ``results/bench/fixed_cost.json``).

    python benchmarks/fixed_cost.py [--repeats 1] [--skip-reproduce]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import meta, write_json

BIN = os.path.join(os.path.dirname(sys.executable), "bipedjax")


def _run(cmd, cache, out):
    env = dict(os.environ, BIPEDJAX_CACHE_DIR=cache)
    if os.path.exists(out):
        shutil.rmtree(out)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd + ["--out", out, "--quiet"], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1, help="fresh-cache rounds per command")
    ap.add_argument("--warm-repeats", type=int, default=3,
                    help="warm-cache runs after each empty-cache run (their median is reported)")
    ap.add_argument("--skip-reproduce", action="store_true")
    ap.add_argument("--out", default="results/bench/fixed_cost.json")
    args = ap.parse_args(argv)
    commands = {"train": [BIN, "train", "--algo", "ede", "--runs", "1", "--generations", "2000"]}
    if not args.skip_reproduce:
        commands["reproduce"] = [BIN, "reproduce"]
    rows = []
    work = tempfile.mkdtemp(prefix="bipedjax-fixed-cost-")
    try:
        for name, cmd in commands.items():
            for rep in range(args.repeats):
                cache = os.path.join(work, f"cache-{name}-{rep}")
                out = os.path.join(work, f"out-{name}")
                empty = _run(cmd, cache, out)
                warm_all = [_run(cmd, cache, out) for _ in range(max(1, args.warm_repeats))]
                warm = float(np.median(warm_all))
                off = _run(cmd, "0", out)
                size = sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(cache) for f in fs)
                rows.append({"command": " ".join(["bipedjax"] + cmd[1:]), "empty_cache_s": empty,
                             "warm_cache_s": warm, "warm_cache_all_s": warm_all, "cache_off_s": off,
                             "cache_bytes": size})
                print(f"{name:9s} empty cache {empty:6.1f} s  warm {warm:6.1f} s (median of "
                      f"{' '.join(f'{w:.1f}' for w in warm_all)})  off {off:6.1f} s  "
                      f"cache {size / 1e6:.1f} MB", flush=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    write_json(args.out, {"meta": meta(repeats=args.repeats), "rows": rows})


if __name__ == "__main__":
    main()
