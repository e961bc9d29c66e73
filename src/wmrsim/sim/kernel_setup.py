"""What the compiled kernels need before numba compiles any: vector width, disk cache, threads.

Every module of compiled kernels (:mod:`wmrsim.sim.kernel_steps`,
:mod:`wmrsim.sim.batch_kernel`, :mod:`wmrsim.sim.block_kernel`,
:mod:`wmrsim.sim.kernels`, :mod:`wmrsim.gym.kernel`) imports this one first, so its
choices are made once a process, before any function is decorated:

- the vector width (:func:`wide_vectors`: 512-bit vectors where the CPU has
  AVX-512, unless ``WMRSIM_VECTOR_WIDTH=256``), which must precede numba's
  CPU target;
- whether numba can cache a file's kernels on disk (:func:`disk_cache`, asked
  by each such file for itself), with one note a process when it cannot
  (:data:`NO_CACHE_NOTE`);
- the stale-cache guard (:func:`drop_stale_cache`): numba keys its disk cache
  on a kernel's own file, so every file of kernels stamps its cache folder
  with the fingerprint of the code it compiles in (:data:`INLINED_MODULES`);
- the threads: a fork-safe threading layer (:func:`fork_safe_layer`), the
  threads a run's work pays for (:func:`thread_count`), the serial or the
  parallel copy of a kernel (:func:`run_threaded`, one parallel launch at a
  time), and Ctrl-C for a running kernel (:func:`interruptible`).
"""

from __future__ import annotations

import math
import os
import threading
from pathlib import Path
from typing import Any

import numpy as np

#: ``WMRSIM_VECTOR_WIDTH=256`` keeps LLVM's own choice of vector width (see :func:`wide_vectors`).
VECTOR_WIDTH_VARIABLE = "WMRSIM_VECTOR_WIDTH"


def wide_vectors() -> bool:
    """Let LLVM use 512-bit vectors on a CPU with AVX-512; return whether the kernels get them.

    LLVM's tuning for Intel's AVX-512 CPUs prefers 256-bit vectors (the first
    such parts lowered their clock under 512-bit code); the vectorised batch
    kernel runs faster with 512-bit ones on the CPUs measured
    (``benchmarks/bench_performance.py``). The choice is made once, when this
    module loads, through numba's process-wide target features
    (``numba.config.CPU_FEATURES``: the host's features and
    ``-prefer-256-bit``), so other numba code in the process gets the same
    preference. It is left alone when the user set ``NUMBA_CPU_NAME`` or
    ``NUMBA_CPU_FEATURES``, set ``WMRSIM_VECTOR_WIDTH=256`` (any value but
    256, 512 or nothing is ignored with a warning), or numba's CPU target was
    set up before this module loaded (by compiling, or even decorating, a
    function). Results are equal to 1e-12 whatever
    the width; bit-identical only on the same kind of CPU with the same setting.
    """
    from numba.core import config, registry
    from numba.core.codegen import get_host_cpu_features

    asked = os.environ.get(VECTOR_WIDTH_VARIABLE, "").strip()
    if asked not in ("", "256", "512"):  # said on every CPU, with AVX-512 or without
        import warnings

        from wmrsim.errors import WmrsimWarning

        warnings.warn(f"{VECTOR_WIDTH_VARIABLE}={asked!r} is neither 256 nor 512: ignored "
                      "(set 256 to keep LLVM's choice of vector width, 512 or nothing for "
                      "512-bit vectors where the CPU has them)", WmrsimWarning, stacklevel=2)
    features = get_host_cpu_features()
    if "+avx512f" not in features.split(","):
        return False
    if config.CPU_FEATURES is not None or config.CPU_NAME is not None:
        return "-prefer-256-bit" in (config.CPU_FEATURES or "")
    started = "_toplevel_target_context" in vars(registry.cpu_target)  # codegen made already
    if asked == "256" or started:
        return False
    config.CPU_FEATURES = features + ",-prefer-256-bit"
    return True


#: Whether the kernels were compiled for 512-bit vectors (:func:`wide_vectors`).
WIDE_VECTORS = wide_vectors()


#: The note, once a process, when numba can keep no compiled kernel on disk (docs/development.md).
NO_CACHE_NOTE = ("numba finds no writable folder for its cache of compiled kernels "
                 "(NUMBA_CACHE_DIR, the package's __pycache__, the user cache folder): the "
                 "kernels are compiled for this process only; set NUMBA_CACHE_DIR to a writable "
                 "folder to keep them")
_NOTED: list[bool] = []


def disk_cache(probe: Any) -> bool:
    """Whether numba can cache the compiled functions of ``probe``'s file on disk (a plain
    function of that file); when it cannot, say so once a process (a :class:`WmrsimWarning`,
    one line) and return False: the kernels are then compiled with ``cache=False``.

    numba tries its cache locators in turn (``NUMBA_CACHE_DIR``; the ``__pycache__`` beside
    the source; the user-wide cache folder, ``~/.cache/numba`` on Linux), each only when it
    can write there; with none, decorating a kernel with ``cache=True`` would raise numba's
    "no locator available" error at import. Asking for ``probe`` costs a directory check and
    a temporary file in the folder found.
    """
    from numba.core.caching import FunctionCache

    try:
        FunctionCache(probe)
    except RuntimeError as error:  # "cannot cache function ...: no locator available ..."
        if "no locator available" not in str(error):
            raise  # numba's own word on its configuration (NUMBA_CACHE_LOCATOR_CLASSES)
        if not _NOTED:
            import warnings

            from wmrsim.errors import WmrsimWarning

            _NOTED.append(True)
            # explicit and source-less: one line, not the line of code beneath it
            warnings.warn_explicit(NO_CACHE_NOTE, WmrsimWarning, __name__, 0, module=__name__)
        return False
    return True


#: The threading layer the kernels ask numba for when the user chose none: TBB where it is
#: installed, else (on Linux) numba's ``workqueue`` -- not GNU OpenMP, numba's default there,
#: which aborts a forked child ("fork() called from a process already using GNU OpenMP").
FORK_SAFE_LAYER = "forksafe"
#: The environment variables by which a user chooses numba's threading layer: then left alone.
LAYER_VARIABLES = ("NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY")


def layer_started() -> bool:
    """Whether numba's threading layer (its thread pool) runs in this process already."""
    from numba.np.ufunc import parallel

    return bool(getattr(parallel, "_is_initialized", False))


def fork_safe_layer() -> str:
    """Ask numba for a fork-safe threading layer (:data:`FORK_SAFE_LAYER`) unless the user
    chose one (:data:`LAYER_VARIABLES`, or ``numba.config.THREADING_LAYER`` set in code) or
    the layer started already; return the request in force.

    The layer is numba's, one per process, chosen when the first parallel kernel runs:
    the request holds for other numba code of the process too. The kernels ask again before
    each parallel run (numba's configuration is reread when a ``NUMBA_`` variable changes).
    """
    from numba.core import config

    if not any(name in os.environ for name in LAYER_VARIABLES) and not layer_started() \
            and str(config.THREADING_LAYER).lower() == "default":
        config.THREADING_LAYER = FORK_SAFE_LAYER
    return str(config.THREADING_LAYER)


fork_safe_layer()

#: Seconds of compiled work that pay for one more thread: waking a pooled thread costs 0.1 to
#: 0.3 ms with the ``workqueue`` layer, on an idle machine or a loaded one
#: (``benchmarks/bench_threads.py``), so a thread gets a millisecond or more of work.
SECONDS_PER_THREAD = 1e-3
#: Estimated seconds of one stage (an rk4 step has four) of one robot's step: the per-robot
#: kernel's (tyres or motors double it), and a lane's of the SIMD block kernels.
SCALAR_STAGE_SECONDS = 30e-9
LANE_STAGE_SECONDS = 3e-9


def thread_limit() -> int:
    """The most threads a kernel run from this thread may use: numba's ``get_num_threads()``
    (a user's ``numba.set_num_threads``) once its threading layer started, else
    ``NUMBA_NUM_THREADS`` (the layer is not started to find out)."""
    from numba.core import config

    if layer_started():
        import numba

        return int(numba.get_num_threads())
    return int(config.NUMBA_NUM_THREADS)


def thread_count(seconds: float, items: int) -> int:
    """Threads for ``seconds`` of estimated work over ``items`` parallel items (robots,
    blocks): ``min(limit, items, ceil(seconds / SECONDS_PER_THREAD))``, at least 1, with the
    limit :func:`thread_limit`. One thread means the serial copy of a kernel: no pool."""
    if seconds <= SECONDS_PER_THREAD or items <= 1:
        return 1
    return max(1, min(thread_limit(), int(items), math.ceil(seconds / SECONDS_PER_THREAD)))


_LAUNCH = [threading.Lock()]  # one parallel run at a time (run_threaded)


def _new_launch_lock() -> None:
    _LAUNCH[0] = threading.Lock()  # a fork while another thread held it would keep it held


if hasattr(os, "register_at_fork"):  # POSIX; Windows has no fork (nor the hook)
    os.register_at_fork(after_in_child=_new_launch_lock)


def run_threaded(parallel: Any, serial: Any, threads: int, *args: Any) -> Any:
    """``serial(*args)`` for one thread, else ``parallel(*args)`` on ``threads`` threads.

    The serial copy is the same code compiled without ``parallel``: it runs in the calling
    thread and never touches numba's thread pool (a pool's start and wake-up cost more than
    small work, its idle threads may spin, and a forked child inherits none). The parallel
    copy runs with ``numba.set_num_threads(threads)`` in the calling thread (numba's count is
    per thread), after :func:`fork_safe_layer`. Parallel runs from several threads take
    turns: the ``workqueue`` layer aborts the process when two threads launch parallel work
    at once, and under any layer each run has the cores it was counted for.
    """
    if threads <= 1:
        return serial(*args)
    import numba

    fork_safe_layer()
    with _LAUNCH[0]:  # the pool's start and its runs: one thread at a time
        previous = numba.get_num_threads()  # starts the layer on the first parallel run
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        try:
            return parallel(*args)
        finally:
            numba.set_num_threads(previous)


def interruptible(kernel, *args):
    """Call ``kernel(*args, cancel)`` so that Ctrl-C stops it within a fraction of a second.

    Compiled code never looks at Python's signals, so from the main thread
    the kernel (compiled ``nogil``) runs in a worker thread while this thread
    waits for it; on :class:`KeyboardInterrupt` (or whatever a signal handler
    raises) it sets the ``cancel`` flag the kernel looks at, waits for the
    kernel to stop and re-raises. From any other thread (where no signal
    arrives) the kernel is called directly. The worker thread gets the caller's
    ``numba.set_num_threads`` limit (:func:`thread_limit`).
    """
    cancel = np.zeros(1, dtype=np.int64)
    if threading.current_thread() is not threading.main_thread():
        return kernel(*args, cancel)
    outcome: list = []
    limit = thread_limit() if layer_started() else None  # numba's count is per thread

    def work() -> None:
        try:
            if limit is not None:
                import numba

                numba.set_num_threads(limit)
            outcome.append((True, kernel(*args, cancel)))
        except BaseException as error:  # noqa: BLE001 - re-raised in the calling thread
            outcome.append((False, error))

    worker = threading.Thread(target=work, name="wmrsim-kernel", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.1)
    except BaseException:  # Ctrl-C, or the command line's own interrupt
        cancel[0] = 1
        worker.join()
        raise
    done, value = outcome[0]
    if not done:
        raise value
    return value


#: Modules whose code the kernels compile in (through ``register_jitable``, inlined
#: functions or module constants), the kernels' own modules among them: numba keys its disk
#: cache on a kernel's own file alone, so each file of kernels fingerprints these too (an
#: edit of any of them recompiles every file's kernels).
INLINED_MODULES = ("wmrsim.physics.equations", "wmrsim.sim.inputs", "wmrsim.sim.integrators",
                   "wmrsim.sim.stepping", "wmrsim.sim.kernel_setup", "wmrsim.sim.kernel_steps",
                   "wmrsim.sim.batch_kernel", "wmrsim.sim.block_kernel")
#: Name of the fingerprint file of :mod:`wmrsim.sim.kernels` beside numba's cache files
#: (each file of kernels has its own, ``wmrsim-<file stem>.fingerprint``).
FINGERPRINT_FILE = "wmrsim-kernels.fingerprint"


def _cache_probe() -> None:
    """Nothing: numba's cache locators are asked about this function (this file's folder)."""


def source_fingerprint(source: str | Path, inlined: tuple[str, ...] = INLINED_MODULES) -> str:
    """SHA-256 of ``source`` (a file of kernels) and of every module in ``inlined``
    (default :data:`INLINED_MODULES`), found without importing them."""
    import hashlib
    import importlib.util

    digest = hashlib.sha256(Path(source).read_bytes())
    for name in inlined:
        digest.update(Path(importlib.util.find_spec(name).origin).read_bytes())
    return digest.hexdigest()


def cache_folder(dispatcher: Any = None) -> Path | None:
    """The folder numba caches ``dispatcher`` in (default the kernels of :mod:`wmrsim.sim`),
    or None when it cannot say.

    Read from a compiled dispatcher's cache locator (numba internals, stable
    since numba 0.49); every kernel of one folder shares the one cache folder,
    so the default asks the locators about a function of this file.
    """
    try:
        if dispatcher is None:
            from numba.core.caching import FunctionCache

            return Path(FunctionCache(_cache_probe)._cache_path)
        return Path(dispatcher._cache._cache_path)
    except (AttributeError, RuntimeError):  # no writable cache folder, or a numba without
        return None  # that attribute


def drop_stale_cache(dispatcher: Any, source: str | Path,
                     inlined: tuple[str, ...] = INLINED_MODULES) -> None:
    """Discard numba's on-disk cache of the kernels of the module ``source`` (whose
    ``dispatcher`` shows the folder) when the code they inline changed.

    numba checks only the module's own timestamp, so an edit to one of the modules
    ``inlined`` would otherwise keep running the old compiled code. The fingerprint of
    all of them (:func:`source_fingerprint`) sits beside the cache (``wmrsim-<stem>.fingerprint``,
    :data:`FINGERPRINT_FILE` for :mod:`wmrsim.sim.kernels`); when it differs, the module's
    cached kernels are removed before any is loaded: each module of kernels calls this as the
    last thing it does on import.
    """
    folder = cache_folder(dispatcher)
    if folder is None:  # pragma: no cover
        return
    fingerprint = source_fingerprint(source, inlined)
    stem = Path(source).stem
    stamp = folder / f"wmrsim-{stem}.fingerprint"
    try:
        if stamp.is_file() and stamp.read_text() == fingerprint:
            return
        for cached in folder.glob(f"{stem}.*.nb[ic]"):
            cached.unlink(missing_ok=True)
        folder.mkdir(parents=True, exist_ok=True)
        stamp.write_text(fingerprint)
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        return
