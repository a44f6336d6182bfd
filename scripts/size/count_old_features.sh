#!/usr/bin/env bash
# Issue #10's line count "for the same features", measured: commit f60d1b9 with the features of
# issues #9, #11 and #12 removed (old_features_f60d1b9.patch.gz: the modules, functions,
# branches, flags, Config fields and results keys they added, and their tests), the package's
# lines counted, and every remaining test file run (the exit status says whether all
# passed). The patch is a measurement of that commit only; later commits change the
# package under it (scripts/count_lines.py gives the upper bound at any commit).
# Run from the repository root:  scripts/size/count_old_features.sh [--tests]
set -euo pipefail
root=$(pwd)
py=${PY:-$root/.venv/bin/python}
wt=$(mktemp -d)
trap 'git -C "$root" worktree remove --force "$wt" >/dev/null 2>&1 || true' EXIT
git -C "$root" worktree add -f --detach "$wt" f60d1b9 >/dev/null
zcat "$root/scripts/size/old_features_f60d1b9.patch.gz" | git -C "$wt" apply --whitespace=nowarn
echo "bipedjax/ at f60d1b9:               $(git -C "$root" ls-tree -r --name-only f60d1b9 bipedjax \
  | grep '\.py$' | while read -r f; do git -C "$root" show "f60d1b9:$f"; done | wc -l) lines"
echo "without the features of #9, #11, #12: $(find "$wt/bipedjax" -name '*.py' -print0 \
  | xargs -0 cat | wc -l) lines"
if [ "${1:-}" = "--tests" ]; then
  (cd "$wt" && PYTHONPATH="$wt" "$py" -c \
    "import bipedjax, sys; f = bipedjax.__file__; print('testing', f); sys.exit(not f.startswith('$wt'))")
  failed=0
  for t in "$wt"/tests/test_*.py; do  # every test file the patch leaves
    (cd "$wt" && PYTHONPATH="$wt" "$py" -m pytest "$t" -p no:cacheprovider | tail -1) || failed=1
  done
  exit $failed
fi
