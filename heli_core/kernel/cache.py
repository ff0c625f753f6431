"""numba's disk cache of the kernel, keyed on every source file of this package.

numba keys a function's cache entry on its own file (modification time and size) only: after a
change to a callee in another room (the plant, the fuzzy controller), its callers would load
their old machine code, which still holds the old callee inlined. So the package keeps a
stamp beside the cache, the SHA-256 of all of its source files; on import, a stamp that does
not match clears the package's cache entries before anything compiles or loads.
(docs/ARCHITECTURE.md, "The kernel package".)
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

PACKAGE_DIR = Path(__file__).resolve().parent
STAMP_NAME = "kernel-sources.sha256"


def source_hash(package_dir: Path = PACKAGE_DIR) -> str:
    """SHA-256 over the names and bytes of the package's .py files, in name order."""
    digest = hashlib.sha256()
    for path in sorted(package_dir.glob("*.py")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def ensure_fresh(dispatchers: Iterable[Any]) -> list[Path]:
    """Clear the package's cache entries in these numba dispatchers' cache folders wherever the
    stamp there differs from the sources' hash, then write the new stamp; returns the files removed."""
    digest = source_hash()
    modules = {path.stem for path in PACKAGE_DIR.glob("*.py")}  # the files the hash covers
    removed: list[Path] = []
    for directory in sorted({Path(d.stats.cache_path) for d in dispatchers}):
        stamp = directory / STAMP_NAME
        try:
            if stamp.read_text().strip() == digest:
                continue
        except OSError:
            pass  # no stamp yet: whatever is cached may be of other sources
        for entry in list(directory.glob("*.nb[ic]")) if directory.is_dir() else []:
            if entry.name.split(".", 1)[0] in modules:
                try:
                    entry.unlink()
                    removed.append(entry)
                except FileNotFoundError:
                    pass  # another process cleared it first
        try:
            directory.mkdir(parents=True, exist_ok=True)
            partial = directory / f"{STAMP_NAME}.{os.getpid()}"
            partial.write_text(digest + "\n")
            partial.replace(stamp)
        except OSError:
            pass  # a read-only cache: numba will not write there either
    return removed
