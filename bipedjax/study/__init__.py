"""The study of trained gaits (docs/RESULTS.md): :mod:`bipedjax.study.analysis` (loop gain,
constant-gait baseline, cross-evaluation, rank test, summaries),
:mod:`bipedjax.study.reproduce` and :mod:`bipedjax.study.preview` (the preview-control
baseline, Kajita 2003). Import the submodules; nothing is imported here."""

__all__: list[str] = []  # submodules only
