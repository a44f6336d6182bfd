"""The fd fitness kernel against a naive vmap and a hand-written variant, and in three carry
layouts, timed side by side in one process per XLA flag set.

Kernels (``--kernels``):

- ``naive``: ``jax.vmap`` of a one-sample model (MODEL.md's equations on (7, 3) point arrays,
  angles by atan2/acos, exp sigmoids), :func:`naive_energy`;
- ``variant``: a self-contained population-minor pure-JAX kernel of the same arithmetic as the
  model (:func:`variant_energy`: time-only (N,) tables, folded tanh sigmoids, unrolled MLP
  on (8, M) and (4, M) rows, both knees in one (2, M) op with one square root per leg, the
  carry ZMP (2, M), moving coordinates (11, M) x 2, E1 and E2 (2, M));
- ``fitness``: ``bipedjax.fitness`` as shipped;
- ``rows`` / ``one-array``: the model's own ``loop.loop_step`` with its carry held as 26 (M,)
  rows or as one (26, M) array (the carry layouts of issue #10).

Each flag set runs in its own process (``--xla``): ``xla-default`` (XLA's own defaults:
``BIPEDJAX_XLA_FLAGS=0``, no ``XLA_FLAGS``), ``import`` (what a plain ``import bipedjax``
sets), ``cli`` (``xla_setup.configure_cpu(devices=1)``, the command line's). In a process the
calls are interleaved (every kernel once per repeat) on the same weights, N(0, sigma^2)
(``--scale``); the median wall time and the median CPU time of the process
(``time.process_time``, less sensitive to other jobs on a shared machine) are reported, with
the ratios to ``variant`` and ``naive``. ``bit_identical``: E equal to ``fitness``'s for every
member.

    python benchmarks/kernel_variants.py [--repeats 11] [--xla xla-default import cli] [--out PATH]
        [--doc PAGE | --doc ''] [--render-only]

Writes ``--out`` (default ``docs/data/kernel_variants.json``) and the newest table of
docs/PERFORMANCE.md's "The kernel against a naive vmap and a hand-written variant" (between
:data:`BEGIN` and :data:`END`; ``--doc ''``: no page); ``--render-only`` writes that section
again from the JSON. ``--section layouts`` (the carry layouts: scripts/regenerate_docs.sh runs
it with ``--kernels fitness rows one-array --xla cli --scale 1``) writes
``docs/data/kernel_layouts.json`` and the table of "Carry layouts of the closed loop" instead
(between :data:`LAYOUTS_BEGIN` and :data:`LAYOUTS_END`; the JSON records which section).

    python benchmarks/kernel_variants.py --section layouts --kernels fitness rows one-array \
        --xla cli --scale 1 [--render-only]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import sys
import time

import numpy as np

from _common import command, git_commit, meta, stamp, tree_state, write_json, write_section

SETTINGS = ("xla-default", "import", "cli")
#: The markers of the section this script writes in docs/PERFORMANCE.md.
BEGIN = "<!-- kernel_variants.py writes from here; do not edit by hand -->"
END = "<!-- kernel_variants.py writes up to here -->"
#: The markers of the carry layouts' section (``--section layouts``).
LAYOUTS_BEGIN = (
    "<!-- kernel_variants.py --section layouts writes from here; do not edit by hand -->"
)
LAYOUTS_END = "<!-- kernel_variants.py --section layouts writes up to here -->"
#: Each section's markers and default JSON.
SECTIONS = {
    "variants": (BEGIN, END, "docs/data/kernel_variants.json"),
    "layouts": (LAYOUTS_BEGIN, LAYOUTS_END, "docs/data/kernel_layouts.json"),
}
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _setup(setting: str) -> None:
    """The flags of ``setting``, before JAX or bipedjax is imported."""
    os.environ.pop("XLA_FLAGS", None)
    if setting == "xla-default":
        os.environ["BIPEDJAX_XLA_FLAGS"] = "0"
    else:
        os.environ.pop("BIPEDJAX_XLA_FLAGS", None)
    from bipedjax import xla_setup  # this script's own imports ran import bipedjax already

    if setting == "import":
        xla_setup.configure_import()  # what that import does in a fresh process
    elif setting == "cli":
        xla_setup.configure_cpu(devices=1)


def variant_energy(weights, config):
    """E (M,) of the population-minor fd kernel the kernel issue describes (M: whole blocks).

    Time-only factors as (N,) tables before the scan; the sigmoids as tanh with the 1/2s
    folded into the weights; the MLP as multiply-adds over (8, M) and (4, M) rows; both knees
    as one (2, M) law-of-cosines computation with one square root per leg; the carry the ZMP
    (2, M), the moving coordinates of the last two samples (11, M) and E1, E2 (2, M).
    """
    import jax
    import jax.numpy as jnp

    from bipedjax.model.reference import zmp_reference

    q, n = config.hidden, config.n_samples
    d1, d2, d3, w = config.d1, config.d2, config.d3, config.w
    m, m0, g = config.link_mass, config.trunk_mass, config.g
    dt = config.dt
    wt = weights.T
    v = 0.5 * wt[: 4 * q].reshape(4, q, -1)
    bh = 0.5 * wt[4 * q : 5 * q]
    ww = wt[5 * q : 9 * q].reshape(q, 4, -1)
    wo = 0.25 * ww
    bo = 0.5 * wt[9 * q : 9 * q + 4] + 0.25 * jnp.sum(ww, 0)
    lo = jnp.stack(config.lo)[:, None]
    span = jnp.stack(config.hi)[:, None] - lo
    pc, ps = lo + 0.5 * span, 0.5 * span
    t = jnp.arange(n, dtype=jnp.float32) * dt
    a = jnp.pi * t / config.t_cycle
    c, s = jnp.cos(a), jnp.sin(a)
    cw = c
    lift = jnp.sin(0.5 * jnp.pi * (1.0 - cw))
    ref = zmp_reference(config)
    hz = d1 + d2 + d3
    dd = d2 * d2 - d3 * d3
    d22 = d2 * d2

    def positions(k_c, k_s, k_cw, k_l, p):
        S, H, h, nn = p[0], p[1], p[2], p[3]
        hx = (-0.25 * k_c) * S
        hy = k_s * nn
        hzz = hz - h
        ax = (-0.5 * k_cw) * S
        az = d1 + k_l * H
        x = jnp.stack([hx, hx - ax])
        z = jnp.stack([hzz - d1, hzz - az])
        y = hy
        rho2 = y * y + z * z
        l2 = x * x + rho2
        inv = 1.0 / l2
        al = 0.5 * (dd + l2)
        ka = al * inv
        kpr = jnp.sqrt(jnp.maximum(d22 * l2 - al * al, 0.0) / rho2) * inv
        kx = ka * x + kpr * rho2
        ky = ka * y - kpr * x * y
        kz = ka * z - kpr * x * z
        return jnp.stack(
            [hx, hy, hzz, ax, az, kx[0], ky[0], kz[0] + d1, kx[1] + ax, ky[1] - w, kz[1] + az]
        )

    def mlp(zx, zy, xr, yr):
        r = xr * v[2] + yr * v[3] + bh
        hid = jnp.tanh(zx * v[0] + zy * v[1] + r)
        out = bo
        for j in range(q):
            out = out + hid[j] * wo[j]
        return pc + ps * jnp.tanh(out)

    mh, mt = 2.0 * m, m0
    zt = config.d4 + 0.5 * config.d0

    def zmp(pos, acc):
        hx, hy, hzz, ax, az, sx, sy, sz, wx, wy, wz = (pos[i] for i in range(11))
        ahx, ahy, ahz, aax, aaz, asx, asy, asz, awx, awy, awz = (acc[i] for i in range(11))
        pts = (
            (m, sx, sy, sz, asx, asy, asz),
            (mh, hx, hy, hzz, ahx, ahy, ahz),
            (mh, ax, -w, az, aax, 0.0, aaz),
            (m, wx, wy, wz, awx, awy, awz),
            (mh, hx, hy - w, hzz, ahx, ahy, ahz),
            (mt, hx, hy - 0.5 * w, hzz + zt, ahx, ahy, ahz),
        )
        den = (2 * m) * g
        nx = 0.0
        ny = 0.0
        for mi, x, y, z, a_x, a_y, a_z in pts:
            fz = mi * (a_z + g)
            mz = mi * z
            den = den + fz
            nx = nx + (fz * x - mz * a_x)
            ny = ny + (fz * y - mz * a_y)
        inv = 1.0 / den
        return nx * inv, ny * inv

    zero = jnp.zeros_like(wt[0])
    rx0, ry0 = ref[0, 0] + zero, ref[0, 1] + zero
    p0 = mlp(rx0, ry0, ref[0, 0], ref[0, 1])
    th = jnp.pi * jnp.stack([-dt, -2 * dt]) / config.t_cycle
    hc, hs = jnp.cos(th), jnp.sin(th)
    hl = jnp.sin(0.5 * jnp.pi * (1.0 - hc))
    pm1 = positions(hc[0], hs[0], hc[0], hl[0], p0)
    pm2 = positions(hc[1], hs[1], hc[1], hl[1], p0)
    inv_dt2 = 1.0 / (dt * dt)

    def body(carry, xs):
        z, p1, p2, e = carry
        k_c, k_s, k_cw, k_l, xr, yr = xs
        p = mlp(z[0], z[1], xr, yr)
        pos = positions(k_c, k_s, k_cw, k_l, p)
        acc = (pos - 2.0 * p1 + p2) * inv_dt2
        zx, zy = zmp(pos, acc)
        ex, ey = xr - zx, yr - zy
        dh = p[1] - config.h_ref
        e = e + jnp.stack([ex * ex + ey * ey, dh * dh])
        return (jnp.stack([zx, zy]), pos, p1, e), None

    init = (jnp.stack([rx0, ry0]), pm1, pm2, jnp.stack([zero, zero]))
    (_, _, _, e), _ = jax.lax.scan(body, init, (c, s, cw, lift, ref[:, 0], ref[:, 1]))
    ee = config.lam * e[0] + (1.0 - config.lam) * e[1]
    ok = jnp.isfinite(ee) & jnp.all(jnp.isfinite(weights), axis=1)
    return jnp.where(ok, ee, jnp.inf)


def naive_energy(wv, config):
    """E () of one weight vector (D,): MODEL.md's equations on one sample, (7, 3) point arrays,
    angles by atan2/acos and knees by sin/cos, exp sigmoids (what ``jax.vmap`` is given)."""
    import jax
    import jax.numpy as jnp

    from bipedjax.model.reference import zmp_reference

    q, n = config.hidden, config.n_samples
    d1, d2, d3, w = config.d1, config.d2, config.d3, config.w
    m, m0, g = config.link_mass, config.trunk_mass, config.g
    dt, tc = config.dt, config.t_cycle
    V = wv[: 4 * q].reshape(4, q)
    bh = wv[4 * q : 5 * q]
    W = wv[5 * q : 9 * q].reshape(q, 4)
    bo = wv[9 * q :]
    lo = jnp.stack(config.lo)
    hi = jnp.stack(config.hi)
    sig = jax.nn.sigmoid
    ref = zmp_reference(config)
    masses = jnp.stack([2 * m, m, 2 * m, 2 * m, m, 2 * m, m0])

    def narx(phi):
        return lo + (hi - lo) * sig(sig(phi @ V + bh) @ W + bo)

    def leg(a, qq):
        x, y, z = qq - a
        roll = jnp.arctan2(y, z)
        rho = jnp.sqrt(y * y + z * z)
        l = jnp.sqrt(x * x + rho * rho)
        beta = jnp.arctan2(x, rho)
        alpha = jnp.arccos(jnp.clip((d2 * d2 + l * l - d3 * d3) / (2 * d2 * l), -1, 1))
        phi = beta + alpha
        return a + d2 * jnp.stack(
            [jnp.sin(phi), jnp.cos(phi) * jnp.sin(roll), jnp.cos(phi) * jnp.cos(roll)]
        )

    def points(t, p):
        S, H, h, nn = p
        c, s = jnp.cos(jnp.pi * t / tc), jnp.sin(jnp.pi * t / tc)
        hip = jnp.stack([-(S / 4) * c, nn * s, d1 + d2 + d3 - h])
        hipw = hip - jnp.stack([0.0, w, 0.0])
        sole_x = -(S / 2) * c
        aw = jnp.stack([sole_x, -w, d1 + H * jnp.sin(jnp.pi * (sole_x / S + 0.5))])
        as_ = jnp.stack([0.0, 0.0, d1])
        trunk = 0.5 * (hip + hipw) + jnp.stack([0.0, 0.0, config.d4 + 0.5 * config.d0])
        return jnp.stack([as_, leg(as_, hip), hip, aw, leg(aw, hipw), hipw, trunk])

    def zmp(pt, acc):
        fz = masses * (acc[:, 2] + g)
        den = fz.sum()
        return (
            jnp.stack(
                [
                    (fz * pt[:, 0] - masses * acc[:, 0] * pt[:, 2]).sum(),
                    (fz * pt[:, 1] - masses * acc[:, 1] * pt[:, 2]).sum(),
                ]
            )
            / den
        )

    t = jnp.arange(n, dtype=jnp.float32) * dt
    p0 = narx(jnp.concatenate([ref[0], ref[0]]))
    init = (ref[0], points(-dt, p0), points(-2 * dt, p0), jnp.float32(0), jnp.float32(0))

    def body(carry, xs):
        z, p1, p2, e1, e2 = carry
        tk, rk = xs
        p = narx(jnp.concatenate([z, rk]))
        pt = points(tk, p)
        zk = zmp(pt, (pt - 2 * p1 + p2) / (dt * dt))
        return (zk, pt, p1, e1 + jnp.sum((rk - zk) ** 2), e2 + (p[1] - config.h_ref) ** 2), None

    (_, _, _, e1, e2), _ = jax.lax.scan(body, init, (t, ref))
    e = config.lam * e1 + (1 - config.lam) * e2
    return jnp.where(jnp.isfinite(e), e, jnp.inf)


def _rows(weights, config):
    import jax
    import jax.numpy as jnp

    from bipedjax.model import loop

    """The shipped step, its carry held as 26 separate (M,) rows."""
    net, c0, xs = loop.loop_setup(weights, config)

    def body(c, x):
        zx, zy, p1, p2, e1, e2 = c
        new, _ = loop.loop_step(
            net, config, loop.LoopCarry(zx, zy, jnp.stack(p1), jnp.stack(p2), e1, e2), x
        )
        return (new.zx, new.zy, tuple(new.p1[i] for i in range(11)), p1, new.e1, new.e2), None

    init = (c0.zx, c0.zy, tuple(c0.p1), tuple(c0.p2), c0.e1, c0.e2)
    (_, _, _, _, e1, e2), _ = jax.lax.scan(body, init, xs)
    return e1, e2


def _one_array(weights, config):
    import jax
    import jax.numpy as jnp

    from bipedjax.model import loop

    """The shipped step, its carry held as one (26, M) array."""
    net, c0, xs = loop.loop_setup(weights, config)

    def body(c, x):
        new, _ = loop.loop_step(
            net, config, loop.LoopCarry(c[0], c[1], c[2:13], c[13:24], c[24], c[25]), x
        )
        return jnp.concatenate(
            [new.zx[None], new.zy[None], new.p1, new.p2, new.e1[None], new.e2[None]]
        ), None

    init = jnp.concatenate([c0.zx[None], c0.zy[None], c0.p1, c0.p2, c0.e1[None], c0.e2[None]])
    last, _ = jax.lax.scan(body, init, xs)
    return last[24], last[25]


def _program(kernel):
    import jax
    import jax.numpy as jnp

    from bipedjax.model import loop

    @jax.jit
    def f(w, config):
        config = jax.lax.optimization_barrier(config)
        e1, e2 = kernel(loop._pad(w), config)
        e = config.lam * e1 + (1.0 - config.lam) * e2
        return jnp.where(jnp.isfinite(e), e, jnp.inf)[: w.shape[0]]

    return f


def _kernels(names):
    import jax

    import bipedjax as bj
    from bipedjax.model import loop

    def padded(kernel):
        @jax.jit
        def f(w, config):
            config = jax.lax.optimization_barrier(config)
            return kernel(loop._pad(w), config)[: w.shape[0]]

        return f

    make = {
        "naive": lambda: jax.jit(jax.vmap(naive_energy, in_axes=(0, None))),
        "variant": lambda: padded(variant_energy),
        "fitness": lambda: jax.jit(lambda w, c: bj.fitness(w, c)),
        "rows": lambda: _program(_rows),
        "one-array": lambda: _program(_one_array),
    }
    return {k: make[k]() for k in names}


def _child(args) -> list[dict]:
    _setup(args.xla)
    import jax.numpy as jnp

    import bipedjax as bj

    cfg = bj.Config()
    kernels = _kernels(args.kernels)
    rng = np.random.default_rng(0)
    rows = []
    for npop in args.sizes:
        w = jnp.asarray(rng.normal(0.0, args.scale, (npop, cfg.dim)).astype(np.float32))
        ref = np.asarray(bj.fitness(w, cfg))
        same = {k: bool(np.array_equal(np.asarray(f(w, cfg)), ref)) for k, f in kernels.items()}
        wall = {k: [] for k in kernels}
        cpu = {k: [] for k in kernels}
        for _ in range(args.repeats):
            for k, f in kernels.items():
                t0, c0 = time.perf_counter(), time.process_time()
                f(w, cfg).block_until_ready()
                wall[k].append(time.perf_counter() - t0)
                cpu[k].append(time.process_time() - c0)
        for k in kernels:
            rows.append(
                {
                    "xla": args.xla,
                    "pop_size": npop,
                    "kernel": k,
                    "evals_per_s": npop / float(np.median(wall[k])),
                    "cpu_evals_per_s": npop / float(np.median(cpu[k])),
                    "bit_identical": same[k],
                    "wall_s": wall[k],
                    "cpu_s": cpu[k],
                }
            )
    return rows


def _ratio(rows, r, key, base):
    ref = [
        x
        for x in rows
        if x["xla"] == r["xla"] and x["pop_size"] == r["pop_size"] and x["kernel"] == base
    ]
    return f"{r[key] / ref[0][key]:.2f}" if ref else "-"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 500])
    ap.add_argument("--scale", type=float, default=0.5, help="sigma of the N(0, sigma^2) weights")
    ap.add_argument(
        "--kernels",
        nargs="+",
        default=["naive", "variant", "fitness"],
        choices=["naive", "variant", "fitness", "rows", "one-array"],
    )
    ap.add_argument("--xla", nargs="+", default=list(SETTINGS), choices=SETTINGS)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument(
        "--section",
        choices=list(SECTIONS),
        default="variants",
        help="the section of --doc to write: the naive / variant / fitness table (variants) or "
        "the carry layouts' (layouts)",
    )
    ap.add_argument("--out", default=None, help="the JSON (default: the section's, docs/data/)")
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs", "PERFORMANCE.md"))
    ap.add_argument("--render-only", action="store_true", help="only --doc, from --out's JSON")
    args = ap.parse_args(argv)
    if args.out is None:
        args.out = SECTIONS[args.section][2]
    if args.render_only:
        with open(args.out) as fh:
            write_doc(json.load(fh), args.doc, args.out)
        return None
    if args.child:
        args.xla = args.xla[0]
        json.dump(_child(args), sys.stdout)
        return None

    rows = []
    started = datetime.datetime.now(datetime.timezone.utc)
    load_start = os.getloadavg()[0]
    for setting in args.xla:  # one process per flag set (XLA reads its flags once)
        cmd = [
            sys.executable,
            os.path.abspath(__file__),
            "--child",
            "--xla",
            setting,
            "--repeats",
            str(args.repeats),
            "--scale",
            str(args.scale),
            "--sizes",
            *map(str, args.sizes),
            "--kernels",
            *args.kernels,
        ]
        env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "BIPEDJAX_XLA_FLAGS")}
        out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
        rows += json.loads(out)
    extra = {}
    if args.section != "variants":  # the variants' JSON keeps the keys it always had
        extra = dict(
            section=args.section,
            argv=sys.argv[1:] if argv is None else list(argv),
            dirty=tree_state("bipedjax")["dirty"],
        )
    data = {
        "meta": meta(
            repeats=args.repeats,
            scale=args.scale,
            kernels=args.kernels,
            commit=git_commit(),
            started=started.isoformat(timespec="minutes"),
            loadavg_start=load_start,
            **extra,
        ),
        "rows": rows,
    }
    print(render(data, args.out))
    write_json(args.out, data)
    if args.doc:
        write_doc(data, args.doc, args.out)
    return rows


def render(data: dict, source: str) -> str:
    """The table of one run (``source``: its JSON) with its stamp."""
    m, rows = data["meta"], data["rows"]
    if m.get("section", "variants") == "layouts":
        return render_layouts(data, source)
    lines = [
        f"`python benchmarks/kernel_variants.py --repeats {m['repeats']}`, "
        f"{m['started'].replace('T', ' ')[:16]} UTC, commit {m['commit']}, "
        f"{m.get('cpu_model') or m['machine']}, {m['cpus']} CPUs, jax {m['jax']} (load average "
        f"{m['loadavg_start']:.1f} at the start, {m['loadavg_end'][0]:.1f} at the end; the CPU "
        f"time of the process, `time.process_time`, is the steadier column); weights "
        f"N(0, {m['scale']:g}^2), {m['repeats']} interleaved repeats, medians. Written by the "
        f"script from `{source}` (`--render-only` writes it again).",
        "",
        "| XLA flags | NP | kernel | evals/s (wall) | evals/s (CPU) | vs variant (wall / CPU) "
        "| vs naive (wall / CPU) | E bit-identical to fitness |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['xla']} | {r['pop_size']} | {r['kernel']} | {r['evals_per_s']:.0f} | "
            f"{r['cpu_evals_per_s']:.0f} | {_ratio(rows, r, 'evals_per_s', 'variant')} / "
            f"{_ratio(rows, r, 'cpu_evals_per_s', 'variant')} | "
            f"{_ratio(rows, r, 'evals_per_s', 'naive')} / "
            f"{_ratio(rows, r, 'cpu_evals_per_s', 'naive')} | "
            f"{'yes' if r['bit_identical'] else 'no'} |"
        )
    fit = [r for r in rows if r["kernel"] == "fitness"]
    if fit and {"variant", "naive"} <= {r["kernel"] for r in rows}:

        def ratio(r, base, key):
            b = next(
                x
                for x in rows
                if x["kernel"] == base and (x["xla"], x["pop_size"]) == (r["xla"], r["pop_size"])
            )
            return r[key] / b[key]

        v = [min(ratio(r, "variant", k) for k in ("evals_per_s", "cpu_evals_per_s")) for r in fit]
        lines += [
            "",
            "The issue's kernel targets in this run: fitness against the variant >= 1.0 in every "
            f"cell (lowest of wall and CPU: {min(v):.2f}, {'met' if min(v) >= 1.0 else 'not met'})"
            + "".join(
                f"; with a plain import, >= {want:g}x the naive vmap at NP = {r['pop_size']} "
                f"(wall {ratio(r, 'naive', 'evals_per_s'):.2f}, CPU "
                f"{ratio(r, 'naive', 'cpu_evals_per_s'):.2f}: "
                + (
                    "met"
                    if min(ratio(r, "naive", k) for k in ("evals_per_s", "cpu_evals_per_s")) >= want
                    else "not met"
                )
                + ")"
                for r in fit
                for want in [{50: 4.0, 500: 8.0}.get(r["pop_size"])]
                if r["xla"] == "import" and want
            )
            + ". One run on one host: the ratios move between runs (earlier runs: "
            "[log/PERFORMANCE.md](log/PERFORMANCE.md#the-kernel-against-a-naive-vmap-and-a-hand-"
            "written-variant-benchmarkskernel_variantspy)).",
        ]
    return "\n".join(lines) + "\n"


def render_layouts(data: dict, source: str) -> str:
    """The carry layouts' table of one ``--section layouts`` run (``source``: its JSON)."""
    m, rows = data["meta"], data["rows"]
    lines = [
        f"{command('kernel_variants.py', m['argv'])}, {m['started'].replace('T', ' ')[:16]} "
        f"UTC, {stamp(m)}; XLA flags: "
        + ", ".join(dict.fromkeys(f"`{r['xla']}`" for r in rows))
        + f" (one process each); weights N(0, {m['scale']:g}^2), {m['repeats']} interleaved "
        "repeats, medians; the CPU time of the process (`time.process_time`) is the steadier "
        f"column. Written by the script from `{source}` (`--render-only` writes it again).",
        "",
        "| XLA flags | NP | kernel | evals/s (wall) | evals/s (CPU) | vs fitness (wall / CPU) "
        "| E bit-identical to fitness |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['xla']} | {r['pop_size']} | {r['kernel']} | {r['evals_per_s']:.0f} | "
            f"{r['cpu_evals_per_s']:.0f} | {_ratio(rows, r, 'evals_per_s', 'fitness')} / "
            f"{_ratio(rows, r, 'cpu_evals_per_s', 'fitness')} | "
            f"{'yes' if r['bit_identical'] else 'no'} |"
        )
    return "\n".join(lines) + "\n"


def write_doc(data: dict, doc: str, source: str) -> None:
    """Replace the section of ``doc`` between the markers of the run's section (:data:`BEGIN`
    and :data:`END`, or :data:`LAYOUTS_BEGIN` and :data:`LAYOUTS_END`) by :func:`render`."""
    begin, end, _ = SECTIONS[data["meta"].get("section", "variants")]
    write_section(doc, begin, end, "\n\n" + render(data, source) + "\n")


if __name__ == "__main__":
    main()
