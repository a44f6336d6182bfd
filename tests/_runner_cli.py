"""What the runner's tests share: the tiny size of every training (NP = 8, G = 6, chunk = 2,
R = 3, the real biped fitness in "fd" mode, so that the compiled programs are shared), the
command line called in-process, and views of its files."""

from __future__ import annotations

import hashlib
import os
import shutil

from bipedjax import cli

R, G, NP, SEED, CHUNK = 3, 6, 8, 5, 2
SIZE = [
    "--runs",
    str(R),
    "--generations",
    str(G),
    "--pop-size",
    str(NP),
    "--seed",
    str(SEED),
    "--chunk",
    str(CHUNK),
    "--quiet",
]


def run_cli(*argv) -> int:
    try:
        return cli.main([str(a) for a in argv])
    except SystemExit as e:  # argparse (--help, errors)
        return int(e.code or 0)


def numbers(results: dict) -> list:
    """Everything of results.json that must be reproducible (not timings or the machine)."""
    return [
        {
            k: run[k]
            for k in ("seed", "best_fitness", "best_weights", "history", "evaluations", "E1", "E2")
        }
        for run in results["runs"]
    ]


def snapshot(folder) -> dict:
    """name -> (size, mtime_ns, sha256) of every entry: "nothing changed on disk"."""
    out = {}
    for name in sorted(os.listdir(folder)):
        p = os.path.join(folder, name)
        st = os.stat(p)
        digest = hashlib.sha256(open(p, "rb").read()).hexdigest() if os.path.isfile(p) else None
        out[name] = (st.st_size, st.st_mtime_ns, digest)
    return out


def one_error_line(capsys, prog: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"bipedjax {prog}: error: "), lines[0]
    assert "Traceback" not in err
    return lines[0]


def copy_of(src, dst, names):
    dst.mkdir()
    for name in names:
        shutil.copy2(src / name, dst / name)
    return dst
