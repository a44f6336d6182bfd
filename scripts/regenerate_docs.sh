#!/usr/bin/env bash
# Regenerate every measured number and figure of docs/ from the benchmark scripts.
# Run from the repository root after `make test` (the venv with the test extras); the study
# and the design benchmark take several minutes each on a 2-core CPU. Numbers are noisy on a
# shared machine: the scripts record the load average beside them.
set -euo pipefail
cd "$(dirname "$0")/.."
# the numbers must belong to a commit: refuse a tree with changes (ALLOW_DIRTY=1 to try anyway)
if [ -n "$(git status --porcelain --untracked-files=no)" ] && [ "${ALLOW_DIRTY:-0}" != 1 ]; then
    echo "regenerate_docs.sh: the tree has uncommitted changes; commit them first" >&2
    git status --short --untracked-files=no >&2
    exit 2
fi
echo "regenerating at commit $(git rev-parse --short HEAD) on $(uname -n), $(nproc) CPUs"
PY=${PY:-.venv/bin/python}
if [ "${SKIP_INSTALL:-0}" != 1 ]; then
    $PY -m pip install -q -e ".[test,sim,bench]"
fi
# docs/PERFORMANCE.md's fitness throughput and optimizer bookkeeping sections, docs/data/
$PY benchmarks/fitness_throughput.py --out docs/data/fitness_throughput.json --doc docs/PERFORMANCE.md
$PY benchmarks/optimizer_bookkeeping.py --out docs/data/optimizer_bookkeeping.json \
    --doc docs/PERFORMANCE.md
$PY benchmarks/optimizer_wall_time.py         # the speed section of docs/RESULTS.md
$PY benchmarks/study.py --ablations           # docs/RESULTS.md, docs/img/, docs/data/results.json (hours on 2 cores)
$PY benchmarks/design_targets.py             # docs/DESIGN.md, docs/data/design_targets.json
$PY benchmarks/fixed_cost.py --warm-repeats 7  # PERFORMANCE.md's newest fixed-cost section, docs/data/fixed_cost.json
$PY benchmarks/kernel_variants.py --repeats 31  # PERFORMANCE.md's naive / variant / fitness table, docs/data/kernel_variants.json
# PERFORMANCE.md's carry-layout table, docs/data/kernel_layouts.json
$PY benchmarks/kernel_variants.py --section layouts --kernels fitness rows one-array --xla cli --scale 1
$PY benchmarks/preview_card.py                # docs/PREVIEW.md, the preview-control baseline
$PY benchmarks/double_support.py              # docs/MODEL_NOTES.md, "Double support"
$PY benchmarks/double_support.py --config examples/long_legs.toml --out results/bench/double_support_long_legs.json  # its long-legged robot's entry
$PY benchmarks/multiprocess_overhead.py       # docs/SCALING.md's newest section, docs/data/multiprocess_overhead.json
# the robustness battery's speed: docs/PERFORMANCE.md's section, docs/data/robustness_speed.json
$PY benchmarks/robustness_speed.py --mode open closed --out docs/data/robustness_speed.json \
    --doc docs/PERFORMANCE.md
# docs/ROBUSTNESS.md, docs/data/robustness.json: the baselines and design_targets.py's design gaits
$PY benchmarks/robustness_report.py --design "double support 0.4=results/bench/design/design/results.json"
$PY benchmarks/feedback_gains.py              # docs/FEEDBACK.md, docs/data/feedback_gains.json
$PY benchmarks/reflex_laws.py                 # docs/REFLEX.md, docs/data/reflex_laws.json (reads feedback_gains.json)
# DESIGN.md's closed-loop bullet quotes FEEDBACK.md's and REFLEX.md's data: render it again
$PY benchmarks/design_targets.py --from-json docs/data/design_targets.json
# docs/BENCHMARKS.md: the full COCO campaign (24 functions, dimensions 2-20, instances 1-15,
# 10^4 x D evaluations), in (algorithm, dimension) units: a rerun skips the finished ones, and
# units may run side by side in several processes with the same --out (then --post-only).
# Its time on 2 cores: BENCHMARKS.md, "This run"; for a 10-minute version add
# --instances 1 --budget-mult 400 --reduced "instance 1 only and 400 x D evaluations"
$PY benchmarks/bbob.py --dims 2,3,5,10,20 --functions 1-24 --instances 1-15 --budget-mult 10000 \
    --out results/bbob --doc docs/BENCHMARKS.md
echo "regenerated; review with: git diff --stat docs/"
