"""What the capture tests share: the real data and a table scene with moving cubes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handlfd.geometry import rot_z, transform_from_Rp
from tests.conftest import shared_data_dir

DATA = shared_data_dir()
PHOTO = (DATA / "images" / "hand0.jpg") if DATA else Path("shared-data-missing")
FPHA = (DATA / "fpha" / "Subject_1" / "close_milk" / "1" / "skeleton.txt") if DATA else PHOTO
needs_photo = pytest.mark.skipif(not PHOTO.is_file(), reason="needs ../shared/data (hand photo)")


def table_scene(i: int, n: int) -> dict[int, np.ndarray]:
    """Marker poses in the world (table) frame at frame i of n: the reference, a cube
    standing and a cube sliding and turning."""
    s = i / (n - 1)
    return {
        0: transform_from_Rp(np.eye(3), np.array([-0.1, 0.15, 0.0])),
        2: transform_from_Rp(rot_z(0.4), np.array([0.08, -0.12, 0.06])),
        3: transform_from_Rp(rot_z(-0.3 + 0.8 * s), np.array([-0.05 + 0.15 * s, 0.0, 0.06])),
    }
