"""Segmentation of a processed demonstration into skills (thesis 3.8).

``OnlineSegmenter`` (segmentation while recording) is loaded on first use, so that
importing one module of the stage does not import them all.
"""

from __future__ import annotations

from typing import Any

__all__ = ["OnlineSegmenter"]


def __getattr__(name: str) -> Any:
    if name == "OnlineSegmenter":
        from handlfd.segmentation.online import OnlineSegmenter

        return OnlineSegmenter
    raise AttributeError(f"module 'handlfd.segmentation' has no attribute {name!r}")
