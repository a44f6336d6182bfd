"""Bit-identity of this tree against another commit: E, rollouts, walk-objective gradients,
a walk card and an open-loop rollout of ``Config()``-like settings, compared array by array.

    python scripts/ab_bits.py OLD_REV          (from the repository root)

OLD_REV's package is unpacked with ``git archive`` into a temporary folder; each tree runs
this script's ``--snap`` in its own process (its own package on PYTHONPATH, the same venv)
and the arrays must be equal bit for bit (NaN equal to NaN). A new Config field that is off
by default must pass; exit status 1 names the arrays that differ.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import numpy as np


def snap(path: str) -> None:
    """Write the arrays of the tree on PYTHONPATH to ``path`` (.npz)."""
    from bipedjax.xla_setup import configure_cpu

    configure_cpu(devices=1)
    import jax

    import bipedjax as bj
    from bipedjax.model import PAPER_WEIGHTS
    from bipedjax.sim.replay import open_loop_rollout
    from bipedjax.study.walk import walk_card

    rng = np.random.default_rng(4)
    stable = rng.uniform(-2, 2, 76).astype(np.float32)
    stable[:16] = 0.0
    ws = {
        "paper": np.asarray(PAPER_WEIGHTS, np.float32),
        "zero": np.zeros(76, np.float32),
        "random": rng.uniform(-20, 20, 76).astype(np.float32),
        "stable": stable,
    }
    pop = rng.uniform(-20, 20, (24, 76)).astype(np.float32)
    out = {}
    for accel in ("fd", "ad"):
        for obj in ("paper", "walk"):
            c = bj.Config(accel=accel)
            if obj == "walk":
                c = c.replace(
                    objective="walk", speed_weight=1e-3, lift_weight=1.0, margin_weight=2.0
                )
                grad = jax.grad(lambda w, c=c: bj.fitness(w, c)[0])(stable[None])
                out[f"grad_{accel}"] = np.asarray(grad)
            out[f"pop_{accel}_{obj}"] = np.asarray(bj.objective_terms(pop, c))
            for name, w in ws.items():
                r = bj.rollout(w, c)
                for f in r._fields:
                    out[f"{name}_{accel}_{obj}_{f}"] = np.asarray(getattr(r, f))
    card = walk_card(stable, bj.Config(), simulate=False)
    for k in (
        "min_margin_cm",
        "min_margin_reference_cm",
        "margin_gap_cm",
        "max_joint_speed_deg_s",
        "max_joint_accel_deg_s2",
    ):
        out["card_" + k] = np.asarray(card[k])
    out["card_samples"] = np.asarray(card["samples"]["margin_cm"])
    for i, a in enumerate(open_loop_rollout([9.0, 1.2, 3.0, 2.0], bj.Config())):
        out[f"open_loop_{i}"] = np.asarray(a)
    np.savez(path, **out)


def main(rev: str) -> int:
    root = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        old = os.path.join(tmp, "old")
        os.makedirs(old)
        archive = subprocess.run(
            ["git", "archive", rev, "bipedjax"], check=True, capture_output=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", old], input=archive, check=True)
        files = {}
        for tree, where in (("old", old), ("new", root)):
            files[tree] = os.path.join(tmp, f"{tree}.npz")
            env = {**os.environ, "PYTHONPATH": where}
            subprocess.run(
                [sys.executable, os.path.abspath(__file__), "--snap", files[tree]],
                env=env,
                check=True,
            )
        a, b = np.load(files["old"]), np.load(files["new"])
        bad = [k for k in a.files if not np.array_equal(a[k], b[k], equal_nan=True)]
    print(
        f"{len(a.files)} arrays compared against {rev}: "
        + ("all bit-identical" if not bad else f"{len(bad)} differ: {', '.join(bad)}")
    )
    return 1 if bad else 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--snap":
        snap(sys.argv[2])
    elif len(sys.argv) == 2:
        sys.exit(main(sys.argv[1]))
    else:
        sys.exit(__doc__)
