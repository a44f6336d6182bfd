#!/usr/bin/env bash
# Speed of this tree against another commit, side by side on this machine: the fitness
# throughput and the optimizer bookkeeping benchmarks of each tree, alternating, ROUNDS times.
#   scripts/ab_speed.sh OLD_REV [ROUNDS]      (run from the repository root, after make test)
# Each tree runs its own benchmark scripts with its own package (PYTHONPATH), in the same venv.
# JSON lands in results/bench/ab/<tree>-<round>-*.json; a summary table is printed.
set -euo pipefail
old=${1:?usage: scripts/ab_speed.sh OLD_REV [ROUNDS]}
rounds=${2:-2}
root=$(pwd)
py=${PY:-$root/.venv/bin/python}
out=$root/results/bench/ab
mkdir -p "$out"
wt=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$wt" >/dev/null 2>&1 || true' EXIT
git -C "$root" worktree add -f --detach "$wt" "$old" >/dev/null
for r in $(seq 1 "$rounds"); do
  for tree in old new; do
    dir=$([ $tree = old ] && echo "$wt" || echo "$root")
    (cd "$dir/benchmarks" && PYTHONPATH="$dir" "$py" fitness_throughput.py --numpy-repeats 1 \
        --out "$out/$tree-$r-fitness.json" >/dev/null)
    (cd "$dir/benchmarks" && PYTHONPATH="$dir" "$py" optimizer_bookkeeping.py --algos de ede shade \
        --out "$out/$tree-$r-bookkeeping.json" >/dev/null)
    (cd "$dir" && PYTHONPATH="$dir" "$py" - "$out/$tree-$r-ede.json" <<'PY'
import json, sys, time
from bipedjax.xla_setup import configure_cpu
configure_cpu(devices=1)
import numpy as np
import bipedjax as bj
from bipedjax import optimizers as opt
try:  # the runner's since the host loop moved there; the optimizers' before
    from bipedjax.runner import run
except ImportError:
    run = opt.run
lo, hi = np.full(76, -20, np.float32), np.full(76, 20, np.float32)
fn, res = bj.fitness_fn(bj.Config()), {}
for runs in (1, 10):
    kw = dict(pop_size=50, generations=400, seeds=list(range(runs)), chunk=100, devices=1)
    run("ede", fn, lo, hi, **kw)  # compile
    ts = []
    for _ in range(3):
        t0 = time.perf_counter(); run("ede", fn, lo, hi, **kw); ts.append(time.perf_counter() - t0)
    res[str(runs)] = 1e3 * float(np.median(ts)) / 400
json.dump({"ede_ms_per_generation": res}, open(sys.argv[1], "w"))
PY
    )
  done
done
"$py" - "$out" "$rounds" <<'PY'
import json, sys, statistics as st
out, rounds = sys.argv[1], int(sys.argv[2])
def load(tree, kind):
    return [json.load(open(f"{out}/{tree}-{r}-{kind}.json")) for r in range(1, rounds + 1)]
print("fitness throughput, evaluations/s (median over rounds; each a median of calls)")
for accel in ("fd", "ad"):
    for npop in (50, 500):
        vals = {t: st.median(next(x["jax_evals_per_s"] for x in d["rows"] if x["accel"] == accel and x["pop_size"] == npop)
                             for d in load(t, "fitness")) for t in ("old", "new")}
        print(f"  {accel} NP {npop:3d}: old {vals['old']:9.0f}  new {vals['new']:9.0f}  new/old {vals['new'] / vals['old']:.2f}")
print("EDE on the biped (fd, NP 50), ms per generation, all runs together (median over rounds)")
for runs in ("1", "10"):
    vals = {t: st.median(d["ede_ms_per_generation"][runs] for d in load(t, "ede")) for t in ("old", "new")}
    print(f"  {runs:>2} run(s): old {vals['old']:.3f}  new {vals['new']:.3f}  new/old {vals['new'] / vals['old']:.2f}")
print("optimizer bookkeeping, s per run of the benchmark's generations (median over rounds)")
for algo in ("de", "ede", "shade"):
    def get(d):
        rows = d.get("rows", d.get("results", []))
        row = next(x for x in rows if x.get("algo", x.get("name")) == algo)
        return row.get("run_s", row.get("median_s"))
    vals = {t: st.median(get(d) for d in load(t, "bookkeeping")) for t in ("old", "new")}
    print(f"  {algo:5s}: old {vals['old']:.4f}  new {vals['new']:.4f}  new/old {vals['new'] / vals['old']:.2f}")
PY
