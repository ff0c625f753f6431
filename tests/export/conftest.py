"""The exported controller's tests: the C compiled once per optimization level for the session, and
a summary of the lockstep's largest output differences printed at the end of the run."""

from __future__ import annotations

import shutil

import pytest

from heli_core.export.native import C_DIR, compile_shared

LOCKSTEP_RESULTS: list[tuple[str, str, str, float, bool]] = []  # (preset, scenario, build, worst, figures equal)


@pytest.fixture(scope="session")
def c_libraries(tmp_path_factory) -> dict[str, object]:
    """{"-O0": path, "-O2": path, "-O3": path}: the exported controller as shared libraries."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler (cc or gcc) on PATH: .ci/run installs gcc")
    out = tmp_path_factory.mktemp("export_c")
    return {level: compile_shared(C_DIR, out / f"libhelitune{level}.so", level) for level in ("-O0", "-O2", "-O3")}


def pytest_terminal_summary(terminalreporter) -> None:
    if not LOCKSTEP_RESULTS:
        return
    terminalreporter.section("exported controller against the kernel (lockstep, every sample)")
    worst = max(r[3] for r in LOCKSTEP_RESULTS)
    terminalreporter.write_line(f"{len(LOCKSTEP_RESULTS)} runs; max relative output difference over all: {worst:.3g}")
    for preset, scenario, build, diff, same in LOCKSTEP_RESULTS:
        terminalreporter.write_line(f"  {preset:<13} {scenario:<16} {build:<7} max rel. diff {diff:.3g}  "
                                    f"RMSE and IACS {'equal' if same else 'DIFFERENT'}")
