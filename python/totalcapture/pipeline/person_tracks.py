"""How a capture run carries each person from frame to frame (METHOD.md 5): a warm start from
their previous fit when it is at most `max_gap` frames back, the identity refined over their
first `identity_frames` fitted frames and then held, and the temporal pull's spreads (which are
per frame) widened by the gap. A cold start learns the identity afresh."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._core import FitOptions


@dataclass
class PersonTracks:
    identity_frames: int = 10
    warm_start: bool = True
    max_gap: int = 2
    _previous: dict[int, tuple[int, np.ndarray]] = field(default_factory=dict)   # person -> (frame, params)
    _fitted: dict[int, int] = field(default_factory=dict)                        # person -> frames fitted

    def start(self, person: int, frame: int, base: FitOptions) -> tuple[FitOptions, Optional[np.ndarray]]:
        """The options and the initial parameters (None: a cold start) of `person`'s fit at `frame`."""
        prev = self._previous.get(person)
        warm = self.warm_start and prev is not None and frame - prev[0] <= self.max_gap
        opts = base.replace(warm_start=warm)
        if not warm:
            self._fitted[person] = 0
            return opts, None
        if self._fitted.get(person, 0) < self.identity_frames:
            opts = opts.replace(warm_start_hold_identity=False)   # still learning who this is
        gap = frame - prev[0]
        if gap > 1:
            opts = opts.replace(temporal_pose_sigma_rad=opts.temporal_pose_sigma_rad * gap,
                                temporal_expression_sigma=opts.temporal_expression_sigma * gap)
        return opts, prev[1]

    def fitted(self, person: int, frame: int, params: np.ndarray, warm: bool) -> None:
        """`person` was fitted at `frame` (warm: from their previous fit; a cold fit counts as the first)."""
        self._previous[person] = (frame, params)
        self._fitted[person] = self._fitted.get(person, 0) + 1 if warm else 1

    def failed(self, person: int) -> None:
        """No fit of `person` here: their next frame starts cold."""
        self._previous.pop(person, None)
