"""The study of trained gaits (docs/RESULTS.md): :mod:`bipedjax.study.analysis` (loop gain,
constant-gait baseline, cross-evaluation, rank test, summaries) and
:mod:`bipedjax.study.reproduce`. Import the submodules; nothing is imported here."""
