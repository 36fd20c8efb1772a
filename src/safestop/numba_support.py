"""Numba, when it is there: one place that decides whether compiled kernels are used.

Numba is an optional dependency (extra ``fast``). Set ``SAFESTOP_NO_NUMBA=1`` to run every
kernel's reference implementation instead (the tests compare the two).
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

import numpy as np

#: ``True``, ``False``, ``0`` and ``1`` for the arguments of compiled kernels. Numba types a literal
#: argument at a call site (``True``, ``0``) as a constant and compiles a separate copy of the
#: callee for it, seconds of first-run compilation each; NumPy scalars are typed as plain
#: ``bool`` / ``int64``, so every call site shares one copy of the same code.
TRUE, FALSE, ZERO, ONE = np.bool_(True), np.bool_(False), np.int64(0), np.int64(1)


def optional_njit():
    """``numba.njit``, or None when Numba is missing or disabled by ``SAFESTOP_NO_NUMBA``."""
    if os.environ.get("SAFESTOP_NO_NUMBA"):
        return None
    try:
        from numba import njit
    except ImportError:  # pragma: no cover - exercised without numba
        return None
    return njit


def njit_or_plain(*args, **kwargs):
    """``numba.njit(...)`` when available; otherwise a decorator that leaves the function as is."""
    njit = optional_njit()
    if njit is not None:
        return njit(*args, **kwargs)
    if args and callable(args[0]):
        return args[0]
    return lambda f: f


def formula(fn):
    """One formula for the Python objects and the compiled cycle.

    Returns ``numba.njit(cache=True, _nrt=False)(fn)`` when Numba is available (what compiled
    code calls), ``fn`` itself otherwise. Python callers call :func:`plain` of it: the same source,
    run by the interpreter, which costs about 60 ns a call where the compiled function's dispatch
    from Python costs about 300 ns (a per-cycle formula is called a dozen times by
    ``Supervisor.update``). The same operations in the same order give the same doubles in both.
    A formula allocates nothing (``_nrt=False``, so the loop without reference counting may call
    it) and calls no other formula (its Python form would call the compiled one, with its dispatch).
    """
    njit = optional_njit()
    return njit(cache=True, _nrt=False)(fn) if njit is not None else fn


def plain(f):
    """The Python function of a :func:`formula` (itself without Numba)."""
    return getattr(f, "py_func", f)


def call_omitting(f, *args):
    """``f(*args)`` with its trailing ``None`` arguments left out.

    A kernel's optional argument (``bt=None``) is typed ``omitted`` where compiled code leaves it
    out and ``none`` where Python passes ``None``: two compiled copies of the same kernel, each
    compiled on first use (seconds for the larger ones), and a study's warm-up that compiles
    one of them only. Python callers that leave the trailing ``None`` out share the compiled
    callers' copy.
    """
    n = len(args)
    while n and args[n - 1] is None:
        n -= 1
    return f(*args[:n])


# --- a kernel cache that follows the kernels' sources ---------------------------------------
#: The file, in the package's cache folder, that records which sources the cache was built from.
STAMP_NAME = "safestop-kernel-sources.sha256"


def kernel_sources_digest(package_dir: Path, modules: dict[Path, bytes] | None = None) -> str:
    """SHA-256 over the package's modules that define compiled functions (those naming ``njit``).

    Numba's on-disk cache checks only the source file of the function it caches. A compiled
    function that calls a kernel in another module holds its own compiled copy of that
    kernel, so after an edit of ``kernels.py`` alone (or a ``git pull`` in an editable
    install) the cached caller would silently keep the old kernel. A digest of all of them
    tells when every cache entry of the package is out of date. ``modules``: the
    :func:`compiled_modules` of ``package_dir``, when the caller has read them already.
    """
    if modules is None:
        modules = compiled_modules(package_dir)
    h = hashlib.sha256()
    for path, source in modules.items():
        h.update(path.relative_to(package_dir).as_posix().encode() + b"\0" + source + b"\0")
    return h.hexdigest()


def compiled_modules(package_dir: Path) -> dict[Path, bytes]:
    """The package's modules that define compiled functions (those whose source names
    ``njit`` or applies :func:`formula`), in path order, with their sources."""
    sources = ((p, p.read_bytes()) for p in sorted(package_dir.rglob("*.py")))
    return {p: data for p, data in sources if b"njit" in data or b"@formula" in data}


def _probe() -> None:
    """A function for Numba's cache locators, which want one (only its file matters here)."""


def kernel_cache_dirs(package_dir: Path, modules: dict[Path, bytes]) -> list[Path]:
    """The folders where Numba keeps the cache files of the package's compiled modules, as
    Numba's own cache locators choose them (``NUMBA_CACHE_DIR``, the ``__pycache__`` beside the
    source, or the user's cache folder for a read-only install) for the folders of ``modules``
    (:func:`compiled_modules`); the package root's first."""
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in Numba 0.68
    sources = {package_dir: package_dir / "__init__.py"}
    for module in modules:
        sources.setdefault(module.parent, module)
    out = []
    for source in sources.values():
        for cls in impl._locator_classes:
            loc = cls.from_function(_probe, str(source))
            if loc is not None:
                out.append(Path(loc.get_cache_path()))
                break
    return out


def refresh_kernel_cache(package_dir: Path, dirs: list[Path], modules: dict[Path, bytes] | None = None) -> int:
    """Delete the package's Numba cache files when the compiled modules' sources changed.

    Compares :func:`kernel_sources_digest` with the stamp left in ``dirs[0]``; on a
    difference (or no stamp) removes every ``.nbi`` / ``.nbc`` file of ``dirs`` and writes the
    new stamp. Returns the number of files removed. ``modules`` as for
    :func:`kernel_sources_digest`.
    """
    stamp = dirs[0] / STAMP_NAME
    digest = kernel_sources_digest(package_dir, modules)
    try:
        if stamp.read_text().strip() == digest:
            return 0
    except OSError:
        pass
    removed = 0
    for d in dirs:
        if not d.is_dir():
            continue
        for f in d.iterdir():
            if f.suffix in (".nbi", ".nbc"):
                f.unlink(missing_ok=True)
                removed += 1
    dirs[0].mkdir(parents=True, exist_ok=True)
    tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(digest + "\n")
    tmp.replace(stamp)  # atomic: a concurrent reader sees the old stamp or the new one
    return removed


def _refresh_on_import() -> None:
    if optional_njit() is None:
        return
    package = Path(__file__).resolve().parent
    try:
        modules = compiled_modules(package)  # read once: the folders and the digest both need them
        dirs = kernel_cache_dirs(package, modules)
        if dirs:
            refresh_kernel_cache(package, dirs, modules)
    except OSError as exc:
        warnings.warn(f"safestop: could not check Numba's kernel cache ({exc}); if a kernel module "
                      "was edited, delete the cache files", stacklevel=2)


_refresh_on_import()
