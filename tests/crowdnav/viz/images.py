"""Pixel checks shared by the image tests."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import to_rgb


def pixels_near(image: np.ndarray, colour: str, tolerance: int = 12) -> int:
    """How many pixels of an (H, W, 3) uint8 image are within `tolerance` of `colour`."""
    target = np.array(to_rgb(colour)) * 255
    return int(np.count_nonzero(np.all(np.abs(image[..., :3] - target) <= tolerance, axis=-1)))


def distinct_colours(image: np.ndarray) -> int:
    rgb = image[..., :3].reshape(-1, 3).astype(np.int32)
    return len(np.unique((rgb[:, 0] << 16) | (rgb[:, 1] << 8) | rgb[:, 2]))
