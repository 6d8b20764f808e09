"""LAPACK's banded Cholesky solver (dpbsv) without importing all of scipy.linalg.

``from scipy.linalg.lapack import dpbsv`` runs ``scipy/linalg/__init__.py``, which
imports every linalg module and, through ``scipy._lib._util``, numpy's whole namespace
(``numpy.f2py``, ``numpy.ma``, ``numpy.testing``, ...): about 0.15-0.2 s of a 0.8 s
``handlfd process``, for one Fortran routine. The routine lives in scipy's compiled
module ``scipy/linalg/_flapack``, which needs numpy only; it is loaded here from its
file, without the package around it. It is the same routine, called the same way: the
same bits. Should scipy ever lay its files out otherwise, the ordinary import is used.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from typing import Any

_FLAPACK = "scipy.linalg._flapack"


def _load_flapack() -> Any:
    """scipy's compiled LAPACK wrappers, loaded from their file; None when not found."""
    import importlib.machinery
    import importlib.util
    import sys
    from pathlib import Path

    spec = importlib.util.find_spec("scipy")
    if spec is None or not spec.submodule_search_locations:
        return None
    folder = Path(next(iter(spec.submodule_search_locations))) / "linalg"
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = folder / f"_flapack{suffix}"
        if path.is_file():
            loader = importlib.machinery.ExtensionFileLoader(_FLAPACK, str(path))
            found = importlib.util.spec_from_file_location(_FLAPACK, path, loader=loader)
            if found is None:
                return None
            module = importlib.util.module_from_spec(found)
            loader.exec_module(module)
            # Its initialisation files it in sys.modules; without its package there it would
            # be half-registered: a later ``import scipy.linalg`` loads it the ordinary way
            # (the same compiled functions).
            if sys.modules.get(_FLAPACK) is module:
                del sys.modules[_FLAPACK]
            return module
    return None


@cache
def banded_cholesky_solver() -> Callable[..., Any]:
    """LAPACK's ``dpbsv`` as ``scipy.linalg.lapack.dpbsv`` wraps it (same signature)."""
    import sys

    if "scipy.linalg" in sys.modules:  # already paid for: the ordinary way
        from scipy.linalg.lapack import dpbsv

        return dpbsv
    try:
        module = _load_flapack()
    except ImportError:
        module = None
    if module is None or not hasattr(module, "dpbsv"):
        from scipy.linalg.lapack import dpbsv

        return dpbsv
    return module.dpbsv
