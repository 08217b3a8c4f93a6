"""Random search: uniform networks, the floor every benchmark shows."""
from __future__ import annotations

from .base import Optimiser


class RandomSearch(Optimiser):
    name = "random"
    defaults = dict(batch=100, max_evaluations_default=5000)

    def _setup(self):
        if self.max_evaluations is None and self.max_seconds is None:
            self.max_evaluations = int(self.options["max_evaluations_default"])

    def _step(self):
        n = int(self.options["batch"])
        if self.remaining_evaluations is not None:
            n = max(1, min(n, self.remaining_evaluations))
        values, unobs = self.evaluate(self.random_points(n))
        self.record(values, unobs)
        return None
