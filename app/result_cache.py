"""Finished runs kept for reuse: the same config always gives the same result (the
kernel is deterministic), so a new tab's first run of the default preset, or a return
to settings just seen, costs nothing. Bounded; shared by every session; thread-safe."""

from __future__ import annotations

import threading
from collections import OrderedDict

from sims import SimulationConfig, SimulationResult
from sims.result import OK


class ResultCache:
    """The `capacity` most recently used finished ("ok") results, by config."""

    def __init__(self, capacity: int = 12):
        self.capacity = capacity
        self._lock = threading.Lock()
        self._results: OrderedDict[SimulationConfig, SimulationResult] = OrderedDict()

    def get(self, config: SimulationConfig) -> SimulationResult | None:
        with self._lock:
            result = self._results.get(config)
            if result is not None:
                self._results.move_to_end(config)
            return result

    def put(self, result: SimulationResult) -> None:
        if result.status != OK:
            return
        with self._lock:
            self._results[result.config] = result
            self._results.move_to_end(result.config)
            while len(self._results) > self.capacity:
                self._results.popitem(last=False)

    def __len__(self) -> int:
        with self._lock:
            return len(self._results)
