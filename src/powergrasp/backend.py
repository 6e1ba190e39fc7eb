"""Choice of the kernel backend: compiled (numba) or pure numpy (same algorithms, same numbers to round-off).

``backend`` arguments and the environment variable ``POWERGRASP_BACKEND`` take ``auto`` (numba when it
can be imported, else numpy), ``numba`` or ``numpy``; an explicit argument wins over the variable.
An empty ``POWERGRASP_BACKEND`` counts as unset.

numba is imported only when a kernel is first asked for (never by ``powergrasp analyze``); its
compiled kernels are cached on disk (numba ``cache=True``), so only the first run on a machine
pays the compilation (about two minutes of one core, once: the warm-up took 86 s before the compiled
reduced analysis and ~115 s with it on the benchmark machine, 17 Dec 2026). The cache is never written inside
the installed package: unless the user set ``NUMBA_CACHE_DIR``, it goes to ``$XDG_CACHE_HOME/powergrasp/numba``
(default ``~/.cache/powergrasp/numba``; a private temporary folder when that is not writable), set before
numba is imported (:func:`numba_cache_dir`).

The first call (``auto``): while the on-disk cache is not known to hold every compiled kernel, ``auto`` answers
with the numpy kernels (same numbers) and compiles the numba kernels in the background: one separate process
per cache folder and kernel version (:mod:`powergrasp.kernels._warmup`; a lock file in the cache folder keeps
parallel processes from compiling too), detached from the caller (its own session, low priority, output to
``powergrasp-warmup.log`` in the cache folder; it never delays the caller's exit and, the caller gone, still
finishes the cache). When every kernel is compiled it writes a marker file keyed by the numba version, the
Python version, the CPU and the kernels' sources (:func:`compiled_kernels_ready`); from then on ``auto`` means
numba, in the same process (checked at most twice a second; costs already built keep their backend) and in
every later one. If the compilation failed, ``auto`` stays numpy (the log says why) until a source of the package
changes or a day has passed. :func:`start_background_compile` starts it ahead of the first call (the test
suite does, at its start).

- ``POWERGRASP_BACKEND=numba`` (or ``backend="numba"``): as before, the kernels are compiled in-process when
  first called (waiting for a background compilation that is already running, rather than doing it twice).
- ``POWERGRASP_BACKEND=numpy``: never starts anything (the command line's default).
- ``POWERGRASP_NO_BACKGROUND_COMPILE=1`` (opt-out; ``0`` or empty: the default): nothing runs in the
  background; ``auto`` means numba and compiles in-process on the first call, as before this mechanism.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import InputError, excerpt

if TYPE_CHECKING:
    import subprocess

    from .kernels import Kernels

# hashlib, importlib.util, json, platform, subprocess and tempfile are imported where used: `powergrasp analyze` imports this
# module and never needs them

__all__ = ["BACKENDS", "ENV", "NO_BACKGROUND_ENV", "env_backend", "resolve_backend", "kernels", "numba_available",
           "numba_cache_dir", "background_compile_allowed", "compiled_kernels_ready", "kernel_key",
           "start_background_compile"]

BACKENDS = ("auto", "numba", "numpy")
ENV = "POWERGRASP_BACKEND"
CACHE_ENV = "NUMBA_CACHE_DIR"
NO_BACKGROUND_ENV = "POWERGRASP_NO_BACKGROUND_COMPILE"

_numba_ok: bool | None = None

_KERNELS_DIR = Path(__file__).parent / "kernels"
_SOURCES = ("_numba.py", "__init__.py", "_warmup.py")  # what the compiled kernels and the warm-up are made of
_CHECK_EVERY = 0.5  # s between two looks at the marker while auto answers with numpy
_FAILED_RETRY = 86400.0  # s: a failed background compilation is retried after a day
_WAIT_LIMIT = 1800.0  # s an explicit numba request waits for a running background compilation

_lock = threading.Lock()
_auto_numba = False  # auto means numba in this process (once true, stays true)
_next_check = 0.0
_started = False  # this process tried to start the background compilation
_child: subprocess.Popen | None = None  # the warm-up this process started (polled, so that it is reaped)
_waited = False  # an explicit numba request has waited for a running warm-up (once per process)
_key_memo: dict[str, str] = {}


def _writable_dir(p: Path) -> bool:
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return p.is_dir() and os.access(p, os.W_OK | os.X_OK)


def numba_cache_dir() -> str:
    """Point numba's on-disk cache away from the package folder (unless ``NUMBA_CACHE_DIR`` is set); the folder.

    Called before numba is imported; if numba is already imported, its configuration is updated too
    (numba reads ``NUMBA_CACHE_DIR`` at import). Without a usable folder numba would fall back to the
    ``__pycache__`` next to the kernels' source, inside the installed package.
    """
    user = os.environ.get(CACHE_ENV)
    if user:
        return user
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    folder = base / "powergrasp" / "numba"
    if not _writable_dir(folder):
        import tempfile

        uid = os.getuid() if hasattr(os, "getuid") else os.getpid()
        folder = Path(tempfile.gettempdir()) / f"powergrasp-numba-{uid}"
        _writable_dir(folder)
    os.environ[CACHE_ENV] = str(folder)
    cfg = sys.modules.get("numba.core.config")
    if cfg is not None and not getattr(cfg, "CACHE_DIR", ""):
        cfg.CACHE_DIR = str(folder)  # type: ignore[attr-defined]
    return str(folder)


def numba_available() -> bool:
    """numba can be imported (checked once, by importing the compiled kernels)."""
    global _numba_ok
    if _numba_ok is None:
        numba_cache_dir()
        try:
            from .kernels import _numba  # noqa: F401
            _numba_ok = True
        except ImportError:
            _numba_ok = False
    return _numba_ok


def env_backend() -> str | None:
    """The backend named by ``POWERGRASP_BACKEND`` (lower case), ``None`` when unset or empty.

    Raises:
        InputError: the variable holds something else than auto, numba or numpy.
    """
    raw = os.environ.get(ENV)
    if raw is None or not raw.strip():
        return None
    name = raw.strip().lower()
    if name not in BACKENDS:
        raise InputError(f"unknown backend {excerpt(raw)}", field=f"environment variable {ENV}",
                         hint="valid: auto, numba or numpy; empty or unset: the default, numpy on the command line")
    return name


def background_compile_allowed() -> bool:
    """False when ``POWERGRASP_NO_BACKGROUND_COMPILE`` opts out (1, true, yes, on); unset, empty, 0, false, no,
    off: allowed.

    Raises:
        InputError: the variable holds something else.
    """
    raw = os.environ.get(NO_BACKGROUND_ENV)
    if raw is None or not raw.strip():
        return True
    v = raw.strip().lower()
    if v in ("1", "true", "yes", "on"):
        return False
    if v in ("0", "false", "no", "off"):
        return True
    raise InputError(f"not a yes/no value: {excerpt(raw)}", field=f"environment variable {NO_BACKGROUND_ENV}",
                     hint="1 (no background compilation of the numba kernels) or 0 / empty (the default)")


# --------------------------------------------------------------------------------- the background compilation


def _numba_installed() -> bool:
    import importlib.util

    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        return False


def _cpu() -> str:
    """The CPU as numba's cache sees it, cheaply (no numba import): model and feature flags."""
    import platform

    try:
        with open("/proc/cpuinfo", "rb") as f:
            head = f.read(16384).decode("ascii", "replace")
        keep = [ln for ln in head.split("\n\n")[0].splitlines()
                if ln.split(":")[0].strip() in ("vendor_id", "cpu family", "model", "model name", "flags", "Features",
                                                "CPU implementer", "CPU part")]
        if keep:
            return "\n".join(keep)
    except OSError:
        pass
    return f"{platform.machine()} {platform.processor()}"


def _numba_stamp() -> str:
    """Which numba: its version file's contents (read, not imported)."""
    import hashlib
    import importlib.util

    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.origin:
        return ""
    pkg = Path(spec.origin).parent
    for name in ("_version.py", "__init__.py"):
        try:
            return f"{pkg}:" + hashlib.sha256((pkg / name).read_bytes()).hexdigest()
        except OSError:
            continue
    return str(pkg)


def kernel_key() -> str:
    """The version of the compiled kernels a cache must hold: numba, Python, CPU, the kernels' sources (contents,
    and the path, modification time and size numba's cache checks). Computed once per process."""
    key = _key_memo.get("key")
    if key is None:
        import hashlib
        import json
        import platform

        parts: dict[str, object] = {"numba": _numba_stamp(), "python": sys.version, "machine": platform.machine(),
                                    "cpu": _cpu()}
        for name in _SOURCES:
            p = _KERNELS_DIR / name
            try:
                st = p.stat()
                parts[name] = [str(p), st.st_mtime_ns, st.st_size, hashlib.sha256(p.read_bytes()).hexdigest()]
            except OSError:
                parts[name] = None
        key = hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:20]
        _key_memo["key"] = key
    return key


def _paths(cache: str, key: str) -> dict[str, Path]:
    """The warm-up's files in the cache folder: marker (every kernel compiled), failed, lock, log."""
    base = Path(cache) / f"powergrasp-kernels-{key}"
    return {"ready": base.with_suffix(".ready"), "failed": base.with_suffix(".failed"),
            "lock": base.with_suffix(".lock"), "log": Path(cache) / "powergrasp-warmup.log"}


def _files() -> dict[str, Path]:
    return _paths(numba_cache_dir(), kernel_key())


def compiled_kernels_ready() -> bool:
    """The numba cache holds every kernel compiled for this numba, Python, CPU and kernel source (the marker
    the background compilation writes last); a file check, no numba import."""
    return _files()["ready"].exists()


def _failed_recently(p: Path) -> bool:
    """A background compilation failed less than a day ago and no source of the package changed since."""
    try:
        failed = p.stat().st_mtime
        if time.time() - failed >= _FAILED_RETRY:
            return False
        return all(f.stat().st_mtime < failed for f in Path(__file__).parent.rglob("*.py"))
    except OSError:
        return False


def _lock_free(lock: Path) -> bool:
    """No background compilation holds the lock (a running one keeps it until it exits)."""
    import fcntl

    try:
        fd = os.open(lock, os.O_RDWR)
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)  # releases the lock if taken here


def start_background_compile() -> bool:
    """Start compiling the numba kernels into the cache in a separate, detached process, unless the cache is
    ready, a compilation is running (the lock), one failed recently (:func:`_failed_recently`), the user opted out
    (``POWERGRASP_NO_BACKGROUND_COMPILE``), numba is not installed or the platform has no ``fcntl``; returns
    at once, True if this call started it. Nothing is written outside the cache folder."""
    global _child
    import subprocess

    if not background_compile_allowed() or not _numba_installed():
        return False
    try:
        import fcntl
    except ImportError:  # no flock (Windows): no background compilation
        return False
    files = _files()
    if files["ready"].exists() or _failed_recently(files["failed"]):
        return False
    try:
        fd = os.open(files["lock"], os.O_RDWR | os.O_CREAT, 0o600)
    except OSError:
        return False
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False  # another process is compiling
        if files["ready"].exists():  # finished between the look and the lock
            return False
        src = str(Path(__file__).parent.parent)  # the folder holding this powergrasp: the child imports the same
        env = dict(os.environ)
        env[CACHE_ENV] = numba_cache_dir()
        env["PYTHONPATH"] = os.pathsep.join([src] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        env[ENV] = "numba"
        env.pop(NO_BACKGROUND_ENV, None)
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            env[var] = "1"
        code = "from powergrasp.kernels._warmup import main; main()"
        try:
            with open(files["log"], "ab") as log:
                _child = subprocess.Popen(
                    [sys.executable, "-c", code, kernel_key(), str(fd)], stdin=subprocess.DEVNULL, stdout=log,
                    stderr=log, env=env, cwd=src, close_fds=True, pass_fds=(fd,), start_new_session=True)
        except OSError:
            return False
        return True
    finally:
        os.close(fd)  # the child holds the lock (the same open file) until it exits


def _poll_child() -> None:
    if _child is not None:
        _child.poll()  # reaps it once it has exited


def _auto() -> str:
    """What ``auto`` means now (see the module docstring)."""
    global _auto_numba, _next_check, _started
    if _auto_numba:
        return "numba"
    now = time.monotonic()
    if now < _next_check:
        return "numpy"
    with _lock:
        if _auto_numba:
            return "numba"
        if not _numba_installed():
            _next_check = float("inf")
            return "numpy"
        try:
            import fcntl  # noqa: F401
            flock = True
        except ImportError:
            flock = False
        if not background_compile_allowed() or not flock or "powergrasp.kernels._numba" in sys.modules:
            # as before the background compilation (opted out, or numba already loaded here): compile in-process
            if numba_available():
                _auto_numba = True
                return "numba"
            _next_check = float("inf")
            return "numpy"
        _poll_child()
        if compiled_kernels_ready() and numba_available():
            _auto_numba = True
            return "numba"
        if not _started:
            _started = True
            start_background_compile()
        _next_check = now + _CHECK_EVERY
        return "numpy"


def _wait_for_background_compile() -> None:
    """An explicit numba request: if a background compilation is running, wait for it (once per process) rather
    than compiling the same kernels a second time in-process."""
    global _waited
    if _waited:
        return
    _waited = True
    try:
        import fcntl  # noqa: F401
    except ImportError:
        return
    if not background_compile_allowed():
        return
    files = _files()
    if files["ready"].exists() or not files["lock"].exists():
        return
    deadline = time.monotonic() + _WAIT_LIMIT
    while not _lock_free(files["lock"]) and time.monotonic() < deadline:
        _poll_child()
        time.sleep(0.2)
    _poll_child()


def resolve_backend(backend: str | None = None) -> str:
    """``"numba"`` or ``"numpy"`` for a requested backend (``None``: the environment variable, default auto)."""
    if backend is None:
        name = env_backend() or "auto"
    else:
        name = str(backend).strip().lower()
        if name not in BACKENDS:
            raise InputError(f"unknown backend {excerpt(backend)}", field="backend", hint="valid: auto, numba or numpy")
    if name == "auto":
        return _auto()
    if name == "numba" and not numba_available():
        raise InputError("the numba backend was asked for but numba cannot be imported",
                         field="backend" if backend is not None else ENV, hint="pip install 'powergrasp[numba]', or use numpy")
    return name


def kernels(backend: str | None = None) -> Kernels:
    """The kernel module of a backend (:mod:`powergrasp.kernels._numba` or :mod:`powergrasp.kernels._numpy`),
    which implements the contract :class:`powergrasp.kernels.Kernels` (mypy checks both modules against it)."""
    if resolve_backend(backend) == "numba":
        from .kernels import _numba

        if not _auto_numba:
            _wait_for_background_compile()
        return _numba
    from .kernels import _numpy

    return _numpy
