"""Keep Numba's on-disk cache consistent with the sources compiled into it.

Numba invalidates a cached kernel only when the file of the kernel itself changes, not when a
kernel it calls (in another module), or a constant it reads from another module, does; an edited
controller could silently run stale code inside the cached loop. The cache therefore goes in a
folder named by a fingerprint of the contents of the files whose code can end up inside another
file's kernel: every module a kernel module imports at its top level, and everything those import
in turn (constants modules included, since Numba freezes the globals a kernel reads). A kernel
module that no other kernel module imports (the vision renderer, the real-time loop's tap) is
covered by Numba's own per-file check, so editing it, or any module of the studies, the lab, the
motions, the figures, the results folder, the reports or the CLI, keeps the compiled loop. A
mere touch or checkout changes nothing.

Importing this module configures the cache, once: each package holding kernels imports it first
in its ``__init__`` (Numba fixes a kernel's cache folder when the kernel is decorated), so the
fingerprint is computed when the first kernel is needed, not at ``import shaketable``. Parsing
every file for its imports is most of that cost (0.5 s, every process), so each file's scan is
kept beside the caches, keyed by the digest of its contents: a process whose sources are unchanged
reads and hashes them and parses none. A user's own NUMBA_CACHE_DIR wins.
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import json
import os
import re
import sys
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent

# A decorator that hands a function to Numba's compiler.
_KERNEL_DECORATOR = re.compile(
    rb"^\s*@(?:numba\.)?(?:extending\.)?"
    rb"(?:njit|jit|overload|overload_method|register_jitable|intrinsic|vectorize|guvectorize)\b",
    re.MULTILINE)

_FINGERPRINT = re.compile(r"[0-9a-f]{16}")

_configured = False


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _top_level_imports(source: bytes) -> list[str]:
    """The modules ``source`` imports at module level (the ones whose names a kernel can read;
    imports inside functions run in Python, never inside a kernel), with their parents."""
    found: set[str] = set()
    for node in ast.parse(source).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    # importing a.b.c runs a and a.b first: their top levels count as well
    return sorted({".".join(m.split(".")[:i]) for m in found for i in range(1, m.count(".") + 2)})


def _scan(source: bytes, digest: str, memo: dict[str, list]) -> tuple[bool, list[str]]:
    """(defines a kernel, top-level imports) of ``source``, from ``memo`` when it has
    ``digest``; a new scan is added to it."""
    if digest not in memo:
        memo[digest] = [bool(_KERNEL_DECORATOR.search(source)), _top_level_imports(source)]
    has_kernel, imports = memo[digest]
    return has_kernel, imports


def _memo_path() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "shaketable" / "numba" / "scans.json"


def _load_memo(path: Path | None) -> dict[str, list]:
    if path is None:
        return {}
    try:
        memo = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(memo, dict):
        return {}
    return {k: v for k, v in memo.items()
            if isinstance(v, list) and len(v) == 2 and isinstance(v[0], bool)
            and isinstance(v[1], list) and all(isinstance(m, str) for m in v[1])}


def _save_memo(path: Path, memo: dict[str, list]) -> None:
    with contextlib.suppress(OSError):  # a read-only cache: scan again next time
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(memo))
        os.replace(tmp, path)


def _sources(root: Path, memo_path: Path | None) -> list[tuple[Path, bytes]]:
    """(path, contents) of the files of :func:`compiled_sources`."""
    package = root.name
    modules = {_module_name(p, root): p for p in root.rglob("*.py")}
    sources = {m: p.read_bytes() for m, p in modules.items()}
    digests = {m: hashlib.sha1(src).hexdigest() for m, src in sources.items()}
    memo = _load_memo(memo_path)
    known = set(memo)
    scans = {m: _scan(sources[m], digests[m], memo) for m in modules}
    if memo_path is not None and set(memo) != known:
        # only the current files' scans: the memo does not grow with every edit
        _save_memo(memo_path, {digests[m]: memo[digests[m]] for m in modules})

    def imports(m: str) -> list[str]:
        return [i for i in scans[m][1] if i in modules and i != package]

    pending = [i for m in modules if scans[m][0] for i in imports(m)]
    closure: set[str] = set()
    while pending:
        m = pending.pop()
        if m not in closure:
            closure.add(m)
            pending.extend(imports(m))
    return sorted((modules[m], sources[m]) for m in closure)


def compiled_sources(root: Path = _PACKAGE) -> list[Path]:
    """The files whose contents can be compiled into, or baked into, another file's kernel.

    Parameters
    ----------
    root : Path
        The package's folder (the installed one by default).

    Returns
    -------
    list of Path
        Sorted: the top-level import closure of the package's kernel modules.
    """
    return [path for path, _ in _sources(root, None)]


def fingerprint(root: Path = _PACKAGE, memo_path: Path | None = None) -> str:
    """A digest of the names and contents of :func:`compiled_sources`; ``memo_path`` keeps
    the files' scans between processes (none: every file is parsed)."""
    h = hashlib.sha1()
    for path, source in _sources(root, memo_path):
        h.update(str(path.relative_to(root)).encode())
        h.update(source)
    return h.hexdigest()[:16]


def configure() -> None:
    """Point NUMBA_CACHE_DIR at the folder of the current sources' fingerprint (once)."""
    global _configured
    if _configured:
        return
    _configured = True
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    memo = _memo_path()
    cache = memo.parent / fingerprint(memo_path=memo)
    try:
        cache.mkdir(parents=True, exist_ok=True)
    except OSError:  # read-only home: fall back to Numba's default placement
        return
    os.environ["NUMBA_CACHE_DIR"] = str(cache)
    _prune(cache.parent, keep=cache, n_keep=4)
    if "numba" in sys.modules:
        from numba.core import config

        config.reload_config()


def _prune(root: Path, keep: Path, n_keep: int) -> None:
    """Drop all but the ``n_keep`` most recently used caches (old sources' kernels); other
    folders (a first compile's private copy, sim/compile_ahead.py) are not caches."""
    import shutil

    try:
        dirs = sorted((d for d in root.iterdir()
                       if d.is_dir() and d != keep and _FINGERPRINT.fullmatch(d.name)),
                      key=lambda d: d.stat().st_mtime, reverse=True)
    except OSError:
        return
    for d in dirs[n_keep - 1:]:
        shutil.rmtree(d, ignore_errors=True)


def stamp_name(variant: str) -> str:
    """The file name of ``variant``'s stamp (``*``: every variant's). Numba keys a kernel's
    cache entry by its source file's path as well as by the signature, so a copy of the same
    sources elsewhere (a second checkout) shares the fingerprint's folder but compiles anew:
    the stamp names the package's folder too."""
    where = hashlib.sha1(str(_PACKAGE).encode()).hexdigest()[:8]
    return f"shaketable-loop-{where}-{variant}.compiled"


def _variant_stamp(variant: str) -> Path | None:
    configure()
    root = os.environ.get("NUMBA_CACHE_DIR")
    return Path(root) / stamp_name(variant) if root else None


def loop_is_compiled(variant: str) -> bool:
    """Whether the closed loop ``variant`` (``runner.loop_variant``) is in the cache.

    Told by the stamp :func:`mark_compiled` leaves after a run; with Numba's default cache
    placement there is nothing cheap to look at, and the answer is True.
    """
    stamp = _variant_stamp(variant)
    return stamp is None or stamp.exists()


def mark_compiled(variant: str) -> None:
    stamp = _variant_stamp(variant)
    if stamp is not None:
        with contextlib.suppress(OSError):
            stamp.touch()


configure()
