"""Optional packages: one way to ask for them, one sentence when one is missing.

handlfd's heavy stacks are extras (``pip install 'handlfd[sim]'``: MuJoCo, mink,
movement-primitives; ``ui``: viser; ``capture``: OpenCV, MediaPipe, rosbags); each stage
imports its own lazily, through :func:`require`.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from handlfd.errors import HandlfdError

#: How a module's package is called, and what to install for one outside handlfd's extras.
NAMES = {
    "cv2": "OpenCV",
    "mediapipe": "MediaPipe",
    "movement_primitives": "movement-primitives",
    "mujoco": "MuJoCo",
    "ray": "Ray",
    "yaml": "PyYAML",
}
OUTSIDE = {"yaml": "pyyaml"}


def _sentence(module: str, extra: str | None, what: str, detail: str = "") -> str:
    package = module.split(".")[0]
    how = (
        f"pip install 'handlfd[{extra}]'"
        if extra is not None
        else f"pip install {OUTSIDE.get(package, package)}"
    )
    return f"{what} needs {NAMES.get(package, package)}{detail}: {how}"


def missing(module: str, extra: str | None, what: str) -> str | None:
    """The sentence saying ``module`` is not installed (and which extra brings it), or None
    when it can be imported."""
    try:
        importlib.import_module(module)
    except ImportError:
        return _sentence(module, extra, what)
    return None


def require(
    module: str, extra: str | None, what: str, error: type[HandlfdError] = HandlfdError
) -> ModuleType:
    """``module``, imported; one ``error`` naming the extra to install when it cannot be
    (``extra`` None: a package outside handlfd's extras)."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        detail = "" if exc.name in (module, module.split(".")[0]) else f" ({exc})"
        raise error(_sentence(module, extra, what, detail) + ".") from None
