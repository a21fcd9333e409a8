"""Compiled C libraries, built once and cached on disk, validated before every load.

A library is C source (casadi-generated code and crane_sim's drivers in ``csrc/``) compiled with the
machine's C compiler into ``$CRANE_SIM_CACHE/<name>_<key>.so``. The key is a hash of what determines
the code — the caller's key parts (e.g. a model structure, :mod:`crane_sim.model.structure`), the
driver sources, the compiler, its flags and the casadi version — so finding a cached library never
needs the code to be generated first.

Beside each library a ``.sha256`` file holds the checksum and size of the file as built. A library
whose file does not match (truncated, emptied, overwritten: a crash, a full disk, a bad copy) is never
loaded, since loading a damaged shared object can crash the process; it is rebuilt. Where the cache
cannot be written (read-only, not a folder), the library is built in a private temporary folder each
time; where nothing can be built (no compiler, a compiler that fails or produces no loadable library),
:func:`load_library` returns None after one warning and callers use their Python fallbacks.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import fcntl
import functools
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path

from crane_sim.cache import cache_dir, installed_identity

CSRC = Path(__file__).with_name("csrc")
"""The drivers' C sources (``kernels.h``, ``bdf_newton.c``, ``kernel_map.c``)."""
CFLAGS = ("-O1", "-fPIC", "-std=c99")
"""Compile flags of every source. -O1: the generated code is straight-line arithmetic, which -O2
does not make faster (measured: the stepper and the forward dynamics within noise, bit-identical
results) while it takes 1.6x as long to compile."""
DRIVER_CFLAGS = ("-O2",)
"""Added for the hand-written drivers (the Newton loops, LU, the flat track), whose loops -O2 does
speed up (the flat track 35 % faster, measured), after CFLAGS."""
NO_COMPILE_ENV = "CRANE_SIM_NO_COMPILE"
"""Set (non-empty) to use the Python fallbacks instead of compiled code."""


class BuildError(RuntimeError):
    """A library could not be built or loaded; the message says why."""


def find_compiler() -> str | None:
    """Path of the C compiler ($CC, else cc or gcc), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and (path := shutil.which(name)):
            return path
    return None


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _checksum_line(path: Path) -> str:
    data = path.read_bytes()
    return f"{_digest(data)} {len(data)}\n"


def _is_intact(library: Path) -> bool:
    """The library file is exactly the one a successful build wrote (checksum and size)."""
    try:
        return Path(f"{library}.sha256").read_text() == _checksum_line(library)
    except OSError:
        return False


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; the cache may be shared
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _compile(
    sources: Sequence[Path],
    target: Path,
    compiler: str,
    includes: Sequence[Path],
    drivers: Sequence[Path] = (),
) -> None:
    """Compile ``sources`` (in parallel, one process per core) and link the shared library ``target``;
    those among ``drivers`` with :data:`DRIVER_CFLAGS` too.

    Raises BuildError if a step fails.
    """
    flags = [*CFLAGS, *(f"-I{d}" for d in includes)]
    jobs = [([compiler, *flags, *(DRIVER_CFLAGS if src in drivers else ()), "-c", str(src),
              "-o", f"{target}.{k}.o"], f"{target}.{k}.o")
            for k, src in enumerate(sources)]  # fmt: skip
    running: list[tuple[list[str], subprocess.Popen]] = []
    try:
        for cmd, _ in jobs:
            if len(running) >= (os.cpu_count() or 1):
                _finish(*running.pop(0))
            running.append((cmd, _start(cmd, compiler)))
        while running:
            _finish(*running.pop(0))
    finally:
        for _, proc in running:  # a job failed: stop the others
            proc.kill()
            proc.communicate()
    link = [compiler, "-shared", "-o", str(target), *(obj for _, obj in jobs), "-lm"]
    _finish(link, _start(link, compiler))
    if not target.is_file() or target.stat().st_size == 0:
        raise BuildError(f"the C compiler {compiler} exited 0 but wrote no library")


def _start(cmd: list[str], compiler: str) -> subprocess.Popen:
    try:
        return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    except OSError as exc:
        raise BuildError(f"cannot run the C compiler {compiler}: {exc}") from exc


def _finish(cmd: list[str], proc: subprocess.Popen) -> None:
    _, stderr = proc.communicate()
    if proc.returncode != 0:
        raise BuildError(
            f"C compilation failed ({' '.join(cmd)}): {stderr.strip()[-2000:] or 'no output'}"
        )


def _check_loadable(library: Path, symbols: Iterable[str]) -> ctypes.CDLL:
    try:
        lib = ctypes.CDLL(str(library))
    except OSError as exc:
        raise BuildError(f"the compiled library {library.name} cannot be loaded: {exc}") from exc
    missing = [name for name in symbols if not hasattr(lib, name)]
    if missing:
        raise BuildError(f"the compiled library {library.name} lacks {', '.join(missing)}")
    return lib


@functools.cache
def _private_dir() -> Path:
    """A temporary folder for libraries when the cache cannot be written (removed at exit)."""
    path = Path(tempfile.mkdtemp(prefix="crane_sim_build_"))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def _writable_cache() -> tuple[Path, str | None]:
    """(folder to build in, why the cache is not used or None)."""
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe."):
            pass
    except OSError as exc:
        return _private_dir(), f"{folder} is not a writable folder ({exc.strerror or exc})"
    return folder, None


_LOADED: dict[str, ctypes.CDLL | None] = {}


@functools.cache
def _installed_casadi() -> str:
    """The installed casadi (its code generator writes the code), without importing casadi."""
    return installed_identity("casadi")


def library_key(name: str, key_parts: Iterable[str], sources: Iterable[Path], compiler: str) -> str:
    """Hash of everything that determines a library's code and its build."""
    digest = hashlib.sha256()
    for part in (name, *key_parts, compiler, *CFLAGS, *DRIVER_CFLAGS, _installed_casadi(),
                 sys.platform):  # fmt: skip
        digest.update(part.encode() + b"\0")
    for path in sorted(sources):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:24]


def load_library(
    name: str,
    key_parts: Sequence[str],
    drivers: Sequence[Path],
    generate: Callable[[], dict[str, str]],
    symbols: Sequence[str],
    what: str,
) -> ctypes.CDLL | None:
    """The compiled library ``name`` for ``key_parts``, from the cache or built now; None if impossible.

    Args:
        name: file stem, e.g. ``servo_kernels``.
        key_parts: strings that, with ``drivers``, determine the generated code (e.g. a structure key).
        drivers: hand-written C sources (and headers) compiled in (``.h`` files are only hashed).
        generate: returns {file name: C source} of the generated code; called only to build.
        symbols: functions the library must export (checked after loading).
        what: what the fallback is, for the one warning, e.g. "the servo solver runs on casadi's VM".

    Returns None (after one warning naming the reason) when no library can be built or loaded:
    no compiler, ``CRANE_SIM_NO_COMPILE`` set, or a failing build. Loaded libraries are memoised.
    """
    compiler = find_compiler()
    if compiler is None or os.environ.get(NO_COMPILE_ENV):
        reason = f"{NO_COMPILE_ENV} is set" if compiler else "no C compiler found (set CC)"
        return _fallback(f"{name}:none", f"{reason}: {what}, about 100x slower")
    key = library_key(name, key_parts, drivers, compiler)
    if key in _LOADED:
        return _LOADED[key]
    cached = cache_dir() / f"{name}_{key}.so"
    try:
        if cached.is_file() and _is_intact(cached):
            lib = _check_loadable(cached, symbols)
        else:
            folder, unusable = _writable_cache()
            if unusable is not None:
                warnings.warn(
                    f"compile cache {unusable}: building {name} in a temporary folder, every run",
                    RuntimeWarning,
                    stacklevel=2,
                )
            with _build_lock(folder, f"{name}_{key}"):
                built = folder / cached.name
                if built.is_file() and _is_intact(built):  # another process built it meanwhile
                    lib = _check_loadable(built, symbols)
                else:
                    lib = _build(name, key, folder, drivers, generate, compiler, symbols)
    except (BuildError, OSError) as exc:
        return _fallback(key, f"{exc}; {what}, about 100x slower")
    _LOADED[key] = lib
    return lib


@contextlib.contextmanager
def _build_lock(folder: Path, stem: str) -> Iterator[None]:
    """One builder of a library at a time: parallel processes (the workers of a sweep starting on
    an empty cache) wait for the first one and load what it built instead of compiling it again.

    A folder where no lock file can be made is built in without one (still atomic per file).
    """
    try:
        fd = os.open(folder / f".{stem}.lock", os.O_RDWR | os.O_CREAT, 0o600)
    except OSError:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def _build(
    name: str,
    key: str,
    folder: Path,
    drivers: Sequence[Path],
    generate: Callable[[], dict[str, str]],
    compiler: str,
    symbols: Sequence[str],
) -> ctypes.CDLL:
    """Generate, compile into ``folder`` (atomically, safe for parallel builders), check, load."""
    target = folder / f"{name}_{key}.so"
    with tempfile.TemporaryDirectory(dir=folder, prefix=f".{name}.") as tmp:
        sources = []
        for file_name, code in generate().items():
            path = Path(tmp) / file_name
            path.write_text(code)
            sources.append(path)
        sources += [p for p in drivers if p.suffix == ".c"]
        built = Path(tmp) / target.name
        includes = sorted({p.parent for p in drivers})
        _compile(sources, built, compiler, includes, drivers)
        lib = _check_loadable(built, symbols)  # a broken build must not reach the cache
        checksum = _checksum_line(built)
        os.replace(built, target)  # the loaded mapping follows the file (same inode)
    _write_atomic(Path(f"{target}.sha256"), checksum.encode())
    return lib


def _fallback(key: str, message: str) -> None:
    """Warn (once per library and process) and memoise that this library is not available."""
    if key not in _LOADED or key.endswith(":none"):
        warnings.warn(message, RuntimeWarning, stacklevel=3)
    _LOADED[key] = None
    return None
