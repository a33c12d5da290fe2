#!/usr/bin/env python3
"""Side-by-side throughput: sphericart (PyPI) vs prtbake's SH evaluation, same batch, same threads.

    python3 tools/bench_sphericart.py [--bands 3 5 9 17 33] [--threads 2] [--n 1000000]

Creates (once) a venv in tools/.cache/venv-sphericart with `sphericart` and `numpy`, evaluates
the spherical Fibonacci set of n unit directions (the same formula as the Rust example) with
sphericart.SphericalHarmonics(l_max = bands-1) (sphericart 2.x: orthonormal; the
normalized=True flag of 1.x became this class) at float64 and float32, in blocks of --block
directions per call (both sides; sphericart allocates each call's output), best of 5 runs over
the whole batch, and runs `cargo run --release -p prt-core --example eval_throughput` with the same
arguments. Prints directions/s for both. sphericart orders and signs its real harmonics
differently (no Condon-Shortley phase): irrelevant for speed, so values are not compared.
Thread count: sphericart uses OpenMP, set through OMP_NUM_THREADS before it is imported.
"""
import argparse
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(ROOT, "tools", ".cache", "venv-sphericart")


def ensure_venv():
    py = os.path.join(VENV, "bin", "python")
    if not os.path.exists(py):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
    try:
        subprocess.check_call([py, "-c", "import sphericart, numpy"], stderr=subprocess.DEVNULL)
    except subprocess.CalledProcessError:
        subprocess.check_call([py, "-m", "pip", "install", "-q", "sphericart", "numpy"])
    return py


def measure(bands, threads, n, reps, block):
    """Runs inside the venv (child process, so OMP_NUM_THREADS is set before the import)."""
    import numpy as np
    import sphericart

    i = np.arange(n, dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / n
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = 2.0 * np.pi * np.modf(i * ((np.sqrt(5.0) - 1.0) / 2.0))[0]
    xyz = np.ascontiguousarray(np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1))
    calc = sphericart.SphericalHarmonics(bands - 1)  # orthonormal (2.x; SolidHarmonics is the other)
    for dtype in (np.float64, np.float32):
        blocks = [np.ascontiguousarray(xyz[i:i + block].astype(dtype)) for i in range(0, n, block)]
        run = lambda: [calc.compute(b) for b in blocks]  # noqa: E731
        calc.compute(blocks[0])  # warm up
        best = min(timed(run) for _ in range(reps))
        name = "f64" if dtype == np.float64 else "f32"
        print(f"sphericart {name} bands={bands} l_max={bands - 1} threads={threads} n={n}: "
              f"{n / best:.3e} directions/s ({best * 1e9 / n:.1f} ns/direction)", flush=True)


def timed(f):
    t = time.perf_counter()
    f()
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bands", type=int, nargs="+", default=[3, 5, 9, 17, 33])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--block", type=int, default=65536, help="directions per call (bounds memory)")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        for b in a.bands:
            measure(b, a.threads, a.n, a.reps, a.block)
        return
    py = ensure_venv()
    env = dict(os.environ, OMP_NUM_THREADS=str(a.threads))
    subprocess.check_call(["cargo", "build", "--release", "-q", "-p", "prt-core", "--example", "eval_throughput"], cwd=ROOT)
    exe = os.path.join(ROOT, "target", "release", "examples", "eval_throughput")
    for b in a.bands:
        subprocess.check_call([py, os.path.abspath(__file__), "--child", "--bands", str(b), "--threads", str(a.threads),
                               "--n", str(a.n), "--reps", str(a.reps), "--block", str(a.block)], env=env)
        for extra in ([], ["--f32"]):
            subprocess.check_call([exe, "--bands", str(b), "--threads", str(a.threads), "--n", str(a.n),
                                   "--reps", str(a.reps), "--block", str(a.block)] + extra, cwd=ROOT)


if __name__ == "__main__":
    main()
