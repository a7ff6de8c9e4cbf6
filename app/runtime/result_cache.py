"""Finished runs kept for reuse: the same config always gives the same result (the
kernel is deterministic), so a new tab's first run of the default preset, or a return
to settings just seen, costs nothing. Runs are kept by what determines them
(`SimulationConfig.run_key`: not the gains of the laws that do not run), so a change of
the ANTSMC's g0 reruns the ANTSMC alone: the other laws' runs are the ones before, given
the config asked for. Bounded in bytes; shared by every session; thread-safe."""

from __future__ import annotations

import dataclasses
import threading
from collections import OrderedDict

import numpy as np

from sims import SimulationConfig, SimulationResult
from sims.result import OK

CAPACITY_BYTES = 64 * 1024 * 1024  # about five paper-length runs of all three controllers


def result_bytes(result: SimulationResult) -> int:
    """Memory held by a result's time series."""
    return sum(value.nbytes for value in vars(result).values() if isinstance(value, np.ndarray))


class ResultCache:
    """The most recently used finished ("ok") results, by config, up to `capacity_bytes`."""

    def __init__(self, capacity_bytes: int = CAPACITY_BYTES):
        self.capacity_bytes = capacity_bytes
        self._lock = threading.Lock()
        self._results: OrderedDict[tuple, tuple[SimulationResult, int]] = OrderedDict()
        self._bytes = 0

    def get(self, config: SimulationConfig) -> SimulationResult | None:
        """The run of `config`, or of a config with the same `run_key` given `config` as
        its own (its arrays shared, not copied)."""
        key = config.run_key
        with self._lock:
            entry = self._results.get(key)
            if entry is None:
                return None
            self._results.move_to_end(key)
        result = entry[0]
        return result if result.config == config else dataclasses.replace(result, config=config)

    def put(self, result: SimulationResult) -> None:
        size = result_bytes(result)
        if result.status != OK or size > self.capacity_bytes:
            return
        key = result.config.run_key
        with self._lock:
            old = self._results.pop(key, None)
            self._bytes -= old[1] if old else 0
            self._results[key] = (result, size)
            self._bytes += size
            while self._bytes > self.capacity_bytes:
                _, (_, dropped) = self._results.popitem(last=False)
                self._bytes -= dropped

    def clear(self) -> None:
        with self._lock:
            self._results.clear()
            self._bytes = 0

    @property
    def bytes(self) -> int:
        with self._lock:
            return self._bytes

    def __len__(self) -> int:
        with self._lock:
            return len(self._results)
