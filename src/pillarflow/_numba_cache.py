"""Whether numba may cache compiled kernels, with a fallback when it cannot.

numba's ``cache=True`` looks for a writable ``__pycache__`` beside the module, then for a
cache under the user's home; when neither is writable (a package installed read-only, run
by a user whose ``HOME`` is missing or read-only) the decorator itself raises at import.
:func:`cache_option` is passed as ``cache=`` instead: it probes numba's own locators for
the module's file and, when none works, points numba's cache at a fresh temporary
directory (one warning), or compiles without a cache if even that fails.
"""

from __future__ import annotations

import tempfile
import warnings

from .errors import PillarflowWarning

_STATE: dict[str, object] = {"warned": False, "tmp": None}


def _probe(py_file: str) -> bool:
    from numba.core.caching import CompileResultCacheImpl as CacheImpl

    namespace: dict[str, object] = {}
    exec(compile("def _pillarflow_cache_probe():\n    pass\n", py_file, "exec"), namespace)
    try:
        CacheImpl(namespace["_pillarflow_cache_probe"])
    except (RuntimeError, OSError):
        return False
    return True


def _warn(text: str) -> None:
    if not _STATE["warned"]:
        _STATE["warned"] = True
        # no source line: the warning is one line on stderr, even before the CLI starts
        warnings.warn_explicit(text, PillarflowWarning, "pillarflow", 0,
                               module="pillarflow._numba_cache")


def cache_option(py_file: str) -> bool:
    """``cache=`` value for numba decorators of the module at ``py_file``."""
    try:
        if _probe(py_file):
            return True
        from numba.core import config

        if _STATE["tmp"] is None:
            _STATE["tmp"] = tempfile.mkdtemp(prefix="pillarflow-numba-")
            config.CACHE_DIR = _STATE["tmp"]
        if _probe(py_file):
            _warn(f"numba cannot write its cache beside pillarflow or under HOME; compiled "
                  f"kernels are cached in {_STATE['tmp']} for this process")
            return True
    except OSError:
        pass
    _warn("numba cannot write a cache anywhere; kernels are compiled at every start")
    return False
