"""Problems: what an optimiser sees.  One per method; each evaluates a whole population at once.

A problem has ``dim`` continuous variables with box ``bounds`` (and a mask of which are periodic), and
``evaluate(x)`` for a population ``x`` (P, dim) returning ``(values (P,), unobservable (P,))``.  Networks are
ranked by (unobservable count, value) lexicographically (accuracy spec, "Criteria").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .accuracy import AccuracyModel, CameraBatch, NetworkResult
from .camera import Intrinsics
from .errors import InputError
from .placement import ViewingSphere


@dataclass
class AccuracyProblem:
    """``count`` cameras on a viewing sphere, variables ``(α_1, β_1, …, α_M, β_M)`` in degrees."""

    model: AccuracyModel
    sphere: ViewingSphere
    count: int
    intrinsics: Intrinsics

    def __post_init__(self):
        if isinstance(self.count, bool) or not float(self.count).is_integer() or self.count < 1:
            raise InputError(f"count (number of cameras) must be a whole number ≥ 1, got {self.count!r}")
        self.count = int(self.count)

    @property
    def dim(self) -> int:
        return 2 * self.count

    @property
    def bounds(self) -> np.ndarray:
        """(dim, 2) lower/upper bounds; β's upper bound 360 is the same point as 0."""
        b = np.empty((self.dim, 2))
        b[0::2] = (self.sphere.alpha_min, self.sphere.alpha_max)
        b[1::2] = (0.0, 360.0)
        return b

    @property
    def periodic(self) -> np.ndarray:
        p = np.zeros(self.dim, dtype=bool)
        p[1::2] = True
        return p

    @property
    def group_size(self) -> int:
        """Variables per camera: the criterion is invariant to relabelling these groups."""
        return 2

    def cameras(self, x) -> CameraBatch:
        x = np.asarray(x, dtype=float).reshape(-1, self.count, 2)
        rotation, center = self.sphere.poses(x[..., 0], x[..., 1])
        return CameraBatch.from_poses(rotation, center, self.intrinsics)

    def evaluate(self, x) -> tuple[np.ndarray, np.ndarray]:
        return self.model.network_values(self.cameras(x))

    def target_values(self, x) -> np.ndarray:
        """(P, T) per-target criterion, inf where unobservable: the network's value is the row maximum."""
        return self.model.target_values(self.cameras(x))

    def network(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(rotation (M, 3, 3), centre (M, 3)) of one network."""
        x = np.asarray(x, dtype=float).reshape(self.count, 2)
        return self.sphere.poses(x[:, 0], x[:, 1])

    def unreachable_targets(self, step_deg: float = 2.0) -> np.ndarray:
        """Indices of targets seen from fewer than two camera positions of the search space.

        The sphere is sampled every ``step_deg`` degrees in α and β; such targets are unobservable from any
        network, so no optimiser can help.
        """
        s = self.sphere
        n_alpha = max(2, int(np.ceil((s.alpha_max - s.alpha_min) / step_deg)) + 1)
        A, B = np.meshgrid(np.linspace(s.alpha_min, s.alpha_max, n_alpha), np.arange(0.0, 360.0, step_deg),
                           indexing="ij")
        rotation, center = s.poses(A.ravel(), B.ravel())
        cams = CameraBatch.from_poses(rotation[None], center[None], self.intrinsics)
        seen = self.model.visibility(cams)[0].sum(axis=0)
        return np.flatnonzero(seen < 2)

    def check_reachable(self) -> None:
        never = self.unreachable_targets()
        if len(never):
            s = self.sphere
            raise InputError(
                f"{len(never)} of {len(self.model.targets)} targets (first: target {never[0] + 1}) cannot be seen "
                f"from two positions of the viewing sphere (radius {s.radius:g}, alpha {s.alpha_min:g}-"
                f"{s.alpha_max:g} degrees): widen the alpha range, change the radius or the lens")

    def result(self, x) -> NetworkResult:
        rotation, center = self.network(x)
        return self.model.evaluate_network(rotation, center, self.intrinsics)


def rank_key(values, unobservable) -> np.ndarray:
    """Indices sorting networks best first by (unobservable count, value)."""
    return np.lexsort((np.asarray(values), np.asarray(unobservable)))


def better(value_a, unobs_a, value_b, unobs_b) -> bool:
    """True when network a strictly beats b lexicographically on (unobservable, value)."""
    return (unobs_a, value_a) < (unobs_b, value_b)
