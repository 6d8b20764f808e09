"""ArUco markers: detection and pose on rendered images of cubes on a table."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("cv2", reason="markers need the capture extra (opencv-python)")

from handlfd.capture.markers import MarkerDetector, aruco_dictionary
from handlfd.capture.synthetic import (
    camera_matrix,
    look_at_table,
    noisy,
    render_markers,
    table_image,
)
from handlfd.errors import HandlfdError
from handlfd.geometry import invert_transform, rot_z, transform_from_Rp


@pytest.mark.parametrize("corners", ["lines", "subpix"])
def test_markers_on_cube_tops_are_found_with_their_poses(corners: str) -> None:
    K = camera_matrix()
    detector = MarkerDetector(K, corners=corners)
    rng = np.random.default_rng(3)
    C_T_W = invert_transform(look_at_table(50.0))
    pos, ang, seen, total = [], [], 0, 0
    for _ in range(30):
        truth, centres = {}, []
        while len(truth) < 4:
            c = rng.uniform([-0.12, -0.18], [0.12, 0.18])
            if any(np.linalg.norm(c - q) < 0.1 for q in centres):
                continue
            centres.append(c)
            top = transform_from_Rp(rot_z(rng.uniform(-np.pi, np.pi)), np.array([*c, 0.06]))
            truth[len(truth) + 1] = C_T_W @ top
        found = detector.detect(noisy(render_markers(table_image(), truth, K), rng))
        total += len(truth)
        for mid, T in truth.items():
            if mid in found:
                seen += 1
                est = found[mid][0]
                pos.append(np.linalg.norm(est[:3, 3] - T[:3, 3]))
                dR = est[:3, :3].T @ T[:3, :3]
                ang.append(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))
    # Single frames, 5 cm markers 0.55-0.75 m away. Measured: edge-line corners 0.6 mm and
    # 0.2 deg median, OpenCV's SUBPIX 4.7 mm and 0.9 deg (its corners sit inside the edges).
    assert seen == total
    if corners == "lines":
        assert np.median(pos) < 0.002 and np.median(ang) < 0.5
        assert np.percentile(pos, 95) < 0.005
    else:  # the comparison: markedly worse, which is why handlfd fits its own edges
        assert np.median(pos) > 0.003
    assert 1 not in detector.detect(table_image())  # nothing there, nothing found


def test_unknown_dictionary_is_a_clear_error() -> None:
    with pytest.raises(HandlfdError, match=r"unknown marker dictionary 'DICT_9X9'.*DICT_4X4_50"):
        aruco_dictionary("DICT_9X9")
