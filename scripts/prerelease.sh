#!/usr/bin/env bash
# Pre-release check: the test suite on a fresh clone (what CI runs), the example robots end
# to end, and that no run output is tracked. Run from the repository root.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
git -C "$root" clone -q "$root" "$tmp/clone"
cd "$tmp/clone"
bash .ci/run
for robot in examples/*.toml; do
  .venv/bin/bipedjax design --config "$robot" --budget-s 20 --runs 2 --starts 2 --no-sim \
    --out "$tmp/design-$(basename "$robot" .toml)" --quiet
done
if git -C "$root" ls-files | grep -q '^results/'; then
  echo "results/ is tracked: run outputs belong out of git" >&2; exit 1
fi
echo "pre-release check passed"
