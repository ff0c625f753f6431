"""Curated mutation test of the numba kernel: one-line changes the kernel tests must catch.

mutmut is too slow here (every mutant of the kernel recompiles the whole closed loop), so this
applies a short list of hand-picked mutations one at a time, each to a fresh temporary copy
of the tree (the real files are never edited), runs the kernel tests on the copy and reports
which mutants the tests caught. A mutation is located by an exact source snippet that must
occur exactly once in the kernel package (heli_core/kernel/); if the kernel has changed so that
a snippet is gone, the script stops with an error naming it rather than silently testing nothing.

    .venv/bin/python tools/kernel_mutants.py            # all mutants
    .venv/bin/python tools/kernel_mutants.py penalty    # the ones whose name contains "penalty"

Exit status 0 when every mutant is caught (and the unmutated copy passes), 1 otherwise.
Not run in CI (about a minute per mutant on one core); figures in docs/TESTING.md.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
KERNEL = "heli_core/kernel"  # the package: a snippet is looked for in every one of its files
# the kernel's tests, the quick targeted ones first (pytest -x stops at the first failure); the
# CLI tests of tests/core/test_inputs.py spawn their own processes and test the command line
TESTS = ("tests/core/test_kernel_mutations.py", "tests/core/test_physics.py", "tests/core/test_kernel.py",
         "tests/core/test_rig.py")
_IGNORE_ANYWHERE = shutil.ignore_patterns(".venv", ".git", "__pycache__", ".hypothesis", ".pytest_cache",
                                          "test-artifacts", "node_modules", "*.egg-info")
TOP_LEVEL_ONLY = {"data", "results", "mutants"}  # the service's database, campaign folders (heli_core/data stays)


def COPY_IGNORE(directory: str, names: list[str]) -> set[str]:
    ignored = set(_IGNORE_ANYWHERE(directory, names))
    if Path(directory).resolve() == REPO.resolve():
        ignored |= TOP_LEVEL_ONLY & set(names)
    return ignored


def kernel_sources() -> list[Path]:
    """The kernel package's files, where the snippets are looked for."""
    return sorted((REPO / KERNEL).glob("*.py"))


@dataclass(frozen=True)
class Mutant:
    name: str
    why: str  # what a test must notice
    original: str
    mutated: str

    @property
    def path(self) -> str:
        """The kernel file that holds the snippet (check_snippets makes sure there is one)."""
        holders = [f for f in kernel_sources() if self.original in f.read_text()]
        return str(holders[0].relative_to(REPO)) if holders else KERNEL


MUTANTS: tuple[Mutant, ...] = (
    Mutant("penalty_1_plus", "divergence penalty 2 - t/T becomes 1 + t/T",
           "res[RES_COST] = DIVERGED_COST * (2.0 - t_end / (n * dt))",
           "res[RES_COST] = DIVERGED_COST * (1.0 + t_end / (n * dt))"),
    Mutant("euler_half_step", "explicit Euler advances by dt/2",
           "for j in range(n_state):\n                y[j] += dt * k1[j]",
           "for j in range(n_state):\n                y[j] += 0.5 * dt * k1[j]"),
    Mutant("angle_roll_sign", "an angle disturbance on roll is subtracted",
           "eps_m = eps + d_roll", "eps_m = eps - d_roll"),
    Mutant("angle_pitch_sign", "an angle disturbance on pitch is subtracted",
           "theta_m = theta + d_pitch", "theta_m = theta - d_pitch"),
    Mutant("kp_floor_removed", "K_p = 0 reaches the closed form (P singular)",
           "kp = max(kp, KPD_FLOOR)", "kp = kp"),
    Mutant("kd_floor_removed", "K_d = 0 reaches the closed form (P singular)",
           "kd = max(kd, KPD_FLOOR)", "kd = kd"),
    Mutant("rk4_weight", "RK4 weights k3 by 1 instead of 2",
           "(k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])", "(k1[j] + 2.0 * k2[j] + k3[j] + k4[j])"),
    Mutant("adaptation_sign", "the weight update (eq. 16) loses its minus sign",
           "dy[w_off + i] = -coef[gamma_off + i] * phi[i] * eta * s",
           "dy[w_off + i] = coef[gamma_off + i] * phi[i] * eta * s"),
    Mutant("uncorrected_eq6_7", "u1 without the 1/cos(eps) of the corrected eqs. 6-7",
           "return sgn * math.sqrt(v1 * v1 + (v2 / cos_eps) ** 2)", "return sgn * math.sqrt(v1 * v1 + v2 * v2)"),
    Mutant("reference_rate", "the reference's derivative loses its (1 - r) factor",
           "ds_ref = rate * s_ref * (1.0 - s_ref)", "ds_ref = rate * s_ref"),
    Mutant("iacs_without_u2", "IACS (eq. 21) forgets the pitch control",
           "iacs += (abs(sig[SIG_V1]) + abs(sig[SIG_V2]) + abs(sig[SIG_U2])) * dt",
           "iacs += (abs(sig[SIG_V1]) + abs(sig[SIG_V2])) * dt"),
    Mutant("rotor_floor_ignored", "a rotor's thrust is clipped at the top only",
           "f_front = rotor_thrust(f_front, opt[OPT_F_MIN], opt[OPT_F_MAX])", "f_front = min(f_front, opt[OPT_F_MAX])"),
    Mutant("sampled_state_half_step", "the sampled controller's states advance by T_s / 2",
           "for j in range(Y_FILTER, n_state):\n                y[j] += dt * k1[j]",
           "for j in range(Y_FILTER, n_state):\n                y[j] += 0.5 * dt * k1[j]"),
    Mutant("torque_at_step_start", "the sampled plant's torques from the step's start, not its midpoint",
           "tr, tp, ty = disturbance_torques(t + 0.5 * h, opt, dist_start, dist_mag)", "tr, tp, ty = disturbance_torques(t, opt, dist_start, dist_mag)"),
    Mutant("yaw_never_diverges", "a yaw angle beyond the limit no longer ends the run",
           "if abs(y[Y_EPS]) > limit or abs(y[Y_PSI]) > limit:", "if abs(y[Y_EPS]) > limit:"),
)


def check_snippets(mutants: tuple[Mutant, ...]) -> None:
    """Every snippet occurs exactly once in the real tree, or stop naming the ones that do not."""
    problems = []
    for m in mutants:
        count = sum(f.read_text().count(m.original) for f in kernel_sources())
        if count != 1:
            problems.append(f"{m.name}: snippet found {count} times in {KERNEL}/: {m.original!r}")
    if problems:
        raise SystemExit("kernel_mutants: the source changed, update MUTANTS:\n  " + "\n  ".join(problems))


def fresh_copy(parent: Path) -> Path:
    """A copy of the tree without venv, caches or data; its own numba cache goes inside it."""
    dest = parent / "tree"
    shutil.copytree(REPO, dest, ignore=COPY_IGNORE)
    return dest


def run_tests(tree: Path, timeout: float) -> tuple[str, str]:
    """pytest on the copy, stopping at the first failure: ("passed" | "failed" | "timeout",
    the first failing test)."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1",
               NUMBA_CACHE_DIR=str(tree / ".numba-cache"), CI="true")
    probe = subprocess.run([sys.executable, "-c", "import heli_core; print(heli_core.__file__)"],
                           cwd=tree, env=env, capture_output=True, text=True, check=True)
    if not Path(probe.stdout.strip()).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"kernel_mutants: the copy imports heli_core from {probe.stdout.strip()}")
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
           *TESTS]
    try:
        proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", f"no verdict within {timeout:.0f} s"
    if proc.returncode == 0:
        return "passed", ""
    failed = [line.split(" ", 1)[1].split(" - ")[0] for line in proc.stdout.splitlines()
              if line.startswith(("FAILED ", "ERROR "))]
    return "failed", failed[0] if failed else proc.stdout.strip().splitlines()[-1]


def run_mutant(mutant: Mutant | None, timeout: float) -> tuple[str, str, float]:
    """Apply one mutant (None: the unmutated tree) to a fresh copy and test it."""
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="kernel-mutant-") as tmp:
        tree = fresh_copy(Path(tmp))
        if mutant is not None:
            target = tree / mutant.path
            source = target.read_text()
            target.write_text(source.replace(mutant.original, mutant.mutated, 1))
        outcome, detail = run_tests(tree, timeout)
    return outcome, detail, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("only", nargs="*", help="run only mutants whose name contains one of these")
    parser.add_argument("--timeout", type=float, default=900.0, help="[s] per mutant")
    parser.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    args = parser.parse_args(argv)
    check_snippets(MUTANTS)
    chosen = tuple(m for m in MUTANTS if not args.only or any(s in m.name for s in args.only))
    if not chosen:
        raise SystemExit(f"kernel_mutants: no mutant matches {args.only}; names: {[m.name for m in MUTANTS]}")
    if not args.no_baseline:
        outcome, detail, seconds = run_mutant(None, args.timeout)
        print(f"baseline (unmutated copy): {outcome} {detail}  [{seconds:.0f} s]", flush=True)
        if outcome != "passed":
            return 1
    verdicts = {"failed": "caught  ", "passed": "SURVIVED", "timeout": "TIMEOUT "}
    not_caught = []
    for m in chosen:
        outcome, detail, seconds = run_mutant(m, args.timeout)
        print(f"{verdicts[outcome]} {m.name:20s} {m.why}  [{seconds:.0f} s]"
              + (f"\n         by {detail}" if outcome == "failed" else f"\n         {detail}" if detail else ""),
              flush=True)
        if outcome != "failed":
            not_caught.append(f"{m.name} ({outcome})")
    caught = len(chosen) - len(not_caught)
    print(f"\n{caught} of {len(chosen)} kernel mutants caught ({100.0 * caught / len(chosen):.0f} %)"
          + (f"; not caught: {', '.join(not_caught)}" if not_caught else ""))
    return 1 if not_caught else 0


if __name__ == "__main__":
    sys.exit(main())
