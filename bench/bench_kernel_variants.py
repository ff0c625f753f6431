"""Where a step of the kernel goes, measured by timing variants (issue 12, item 3).

Each variant is heli_core/kernel.py of a revision (`--revision`, default 515c663: the libm
kernel these variants were written on, before the population kernel) with one part removed or
replaced (a text substitution, or a snippet from bench/kernel_variants/), compiled uncached in
this process and timed against that revision's kernel, alternated, one core, on this thread's
CPU time. A variant that removes arithmetic changes the closed loop's behaviour: its run is
only comparable while it does not diverge (a diverged run stops early), so each line prints the variant's cost beside its
time. Each variant compiles uncached (about 30 s each).

Also prints the firing strengths of a population evaluated lane by lane (7 rules x 32
candidates, loops the compiler vectorizes, a polynomial exp) against the scalar firing: the
measured ground for a population-vectorized kernel.

    .venv/bin/python bench/bench_kernel_variants.py [--repeats 10] [--revision REV] [--only TEXT]

Prints figures; it is not a test.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_kernel import kernel_source_of, module_from_source  # noqa: E402
from heli_core.decision import get_preset  # noqa: E402
from heli_core.options import options_for_profile  # noqa: E402
from heli_core.simulate import pack  # noqa: E402

SNIPPETS = Path(__file__).resolve().parent / "kernel_variants"
FIRING_START = """    x1 = min(max(x1, -INPUT_CLAMP), INPUT_CLAMP)
    x2 = min(max(x2, -INPUT_CLAMP), INPUT_CLAMP)
    zmax = -np.inf"""
LIBM_EXP = "p = math.exp(gap) if gap > FIRING_CUTOFF else 0.0"


def _insert_before_lyapunov(source: str, snippet: str) -> str:
    anchor = '@njit(cache=False, error_model="numpy")\ndef lyapunov_p12_p22'
    return source.replace(anchor, snippet + "\n\n" + anchor, 1)


VARIANTS = {
    "firing without exp (1 + gap)": [(LIBM_EXP, "p = (1.0 + gap) if gap > FIRING_CUTOFF else 0.0")],
    "no firing at all (fixed strengths)": [(FIRING_START, FIRING_START.replace(
        "    zmax = -np.inf", "    for i in range(N_RULES):\n        phi[i] = 1.0 / 7.0 + 1e-3 * x1 * i\n    return\n    zmax = -np.inf"))],
    "no atan2 (a rational stand-in)": [("theta_d = math.atan2(sgn * v2, cos_eps * abs(v1))",
                                        "theta_d = (sgn * v2) / (cos_eps * abs(v1) + 1.0)")],
    "no signal stores": [("    sig[SIG_T] = t\n    sig[SIG_EPS] = eps", "    return\n    sig[SIG_T] = t\n    sig[SIG_EPS] = eps")],
    "rule constants c^2 + d^2 hoisted": [
        ("COEF_FUZZY_SIZE = C_CDE + N_RULES", "C_Q = C_CDE + N_RULES\nCOEF_FUZZY_SIZE = C_Q + N_RULES"),
        ("    c[C_CE + 3] = 0.0\n    c[C_CDE + 3] = 0.0\n    return c",
         "    c[C_CE + 3] = 0.0\n    c[C_CDE + 3] = 0.0\n    for i in range(N_RULES):\n"
         "        c[C_Q + i] = 0.5 * (c[C_CE + i] ** 2 + c[C_CDE + i] ** 2)\n    return c"),
        ("z = x1 * c + x2 * d - 0.5 * (c * c + d * d)", "z = x1 * c + x2 * d - coef[C_Q + i]")],
    "libm's exp called directly (no wrapper, no PLT)": [
        ("@snippet", "libm_exp.py"), (LIBM_EXP, "p = libm_exp(gap) if gap > FIRING_CUTOFF else 0.0")],
    "scalar polynomial exp (degree-13 Horner)": [
        ("@snippet", "poly_exp.py"), (LIBM_EXP, "p = poly_exp(gap) if gap > FIRING_CUTOFF else 0.0")],
    "firing on one 8-lane vector (AVX-512 IR, Estrin exp)": [
        ("@snippet", "simd_rules.py"), (FIRING_START, FIRING_START.replace(
            "    zmax = -np.inf", "    _firing_simd(x1, x2, coef, phi)\n    return\n    zmax = -np.inf"))],
}


def load_variant(name: str, substitutions: list[tuple[str, str]], folder: Path, source: str):
    source = source.replace("from numba.extending import intrinsic",
                            "from numba.extending import intrinsic\nfrom llvmlite import ir as llvm_ir")
    for old, new in substitutions:
        if old == "@snippet":
            source = _insert_before_lyapunov(source, (SNIPPETS / new).read_text())
            continue
        if old not in source:
            raise SystemExit(f"variant {name!r}: that revision's kernel does not contain {old[:60]!r}")
        source = source.replace(old, new)
    stem = "kernel_variant_" + "".join(ch if ch.isalnum() else "_" for ch in name)[:40]
    return module_from_source(source, folder / f"{stem}.py")


def cpu_best(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        c0 = time.thread_time()
        fn()
        best = min(best, time.thread_time() - c0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--only", default="", help="run only the variants whose name contains this")
    parser.add_argument("--revision", default="515c663", help="the git revision whose kernel is varied")
    args = parser.parse_args()
    source = kernel_source_of(args.revision)
    numba.set_num_threads(1)
    cases = {"rig": ("rig_mpso", options_for_profile("rig")), "paper": ("paper_mpso", options_for_profile("paper"))}
    print(f"one core, CPU time of this thread, best of {args.repeats} alternated; load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as tmp:
        current = module_from_source(source, Path(tmp) / f"kernel_{args.revision}.py")
        for vname in [v for v in VARIANTS if not args.only or args.only in v]:
            subs = VARIANTS[vname]
            module = load_variant(vname, subs, Path(tmp), source)
            for profile, (preset, options) in cases.items():
                p = pack("nominal", options)
                x = get_preset(preset)
                kargs = (p.plant, p.eta, p.opt, p.dist_start, p.dist_mag)
                base, cost = current.closed_loop_cost(x, *kargs), module.closed_loop_cost(x, *kargs)
                t_new = t_old = np.inf
                for _ in range(args.repeats):
                    t_old = min(t_old, cpu_best(lambda: current.closed_loop_cost(x, *kargs), 1))
                    t_new = min(t_new, cpu_best(lambda: module.closed_loop_cost(x, *kargs), 1))
                # a diverged run stops early and costs DIVERGED_COST * (2 - t_fail / T)
                note = ("diverged, stopped early: time not comparable" if cost >= current.DIVERGED_COST
                        else "ran the whole simulation")
                print(f"{vname:55s} {profile:5s}: {args.revision} {t_old * 1e3:6.2f} ms, variant {t_new * 1e3:6.2f} ms, "
                      f"{t_old / t_new:4.2f}x; cost {base:.6g} -> {cost:.6g} ({note})", flush=True)
    if not args.only:
        firing_lanes_figures()
    print(f"load average {os.getloadavg()[0]:.1f}")


def firing_lanes_figures() -> None:
    from firing_lanes import compare

    scalar, lanes, diff = compare()
    print(f"firing strengths, 7 rules: the kernel's scalar loop {scalar:.1f} ns per candidate; 32 candidates "
          f"lane by lane (vectorized loops, polynomial exp) {lanes:.1f} ns per candidate: {scalar / lanes:.2f}x; "
          f"largest difference {diff:.1e}")


if __name__ == "__main__":
    main()
