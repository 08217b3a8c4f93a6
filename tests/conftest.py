import numpy as np
import pytest

from core import AccuracyModel, Intrinsics, Targets, ViewingSphere

WORKED_INTRINSICS = Intrinsics(lens=35, sensor_width=36, sensor_height=24, sensor_fit="HORIZONTAL",
                               resolution=(1920, 1080))


def grid_targets(n=5, half=0.5):
    g = np.linspace(-half, half, n)
    X, Y = np.meshgrid(g, g)
    pos = np.c_[X.ravel(), Y.ravel(), np.zeros(n * n)]
    return Targets.from_arrays(pos, np.tile([0.0, 0.0, 1.0], (n * n, 1)))


@pytest.fixture
def worked():
    """The spec's worked check: 5x5 plane, radius-2 sphere, 35 mm on 36 mm, 1920x1080 HORIZONTAL."""
    targets = grid_targets()
    return targets, WORKED_INTRINSICS, ViewingSphere(radius=2.0), AccuracyModel(targets)


CLASSIC = np.array([[54.7356, 45.0], [54.7356, 135.0], [54.7356, 225.0], [54.7356, 315.0]])
