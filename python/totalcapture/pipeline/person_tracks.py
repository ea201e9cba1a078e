"""What a sequence fit carries for each person from frame to frame (METHOD.md 5): their last two
fits, how many frames their identity has been refined over since their last cold start, and the
posed mesh of the last fit. A person seen again within `max_gap_frames` is carried on (the fit's
warm start, the tracker's flow and constant-velocity pull); after a longer gap, or a failed fit,
they start cold and learn the identity afresh. The identity is refined over the first
`identity_frames` fitted frames, then held (TrackOptions)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .._core import FitOptions, TrackOptions


@dataclass
class PersonState:
    frame: int                              # the frame of `params`
    params: np.ndarray
    fitted: int = 1                         # frames fitted since this person's last cold start
    before: Optional[tuple[int, np.ndarray]] = None   # (frame, params) of the fit before
    vertices: Optional[np.ndarray] = None   # the mesh of `params`, when posed


@dataclass
class PersonTracks:
    track: TrackOptions = field(default_factory=TrackOptions)
    warm_start: bool = True                 # False: every frame a cold start
    keep_vertices: bool = False             # keep each person's last posed mesh (the tracker's flow starts from it)
    people: dict[int, PersonState] = field(default_factory=dict)

    def previous(self, person: int, frame: int) -> Optional[PersonState]:
        """The person's state if their last fit is recent enough to carry on from, else None."""
        s = self.people.get(person)
        if not self.warm_start or s is None or not 0 < frame - s.frame <= self.track.max_gap_frames:
            return None
        return s

    def hold_identity(self, state: PersonState) -> bool:
        return state.fitted >= self.track.identity_frames

    def before_previous(self, state: PersonState) -> Optional[tuple[int, np.ndarray]]:
        """The fit before the previous one, if recent enough for a velocity estimate."""
        if state.before is None or not 0 < state.frame - state.before[0] <= self.track.max_gap_frames:
            return None
        return state.before

    def fit_start(self, person: int, frame: int, base: FitOptions) -> tuple[FitOptions, Optional[np.ndarray]]:
        """The options and initial parameters (None: a cold start) of a per-frame fit's warm start:
        the previous frame's fit, the identity still learned or held, the temporal pull's spreads
        (per frame) widened by the gap."""
        prev = self.previous(person, frame)
        opts = base.replace(warm_start=prev is not None)
        if prev is None:
            return opts, None
        if not self.hold_identity(prev):
            opts = opts.replace(warm_start_hold_identity=False)   # still learning who this is
        gap = frame - prev.frame
        if gap > 1:
            opts = opts.replace(temporal_pose_sigma_rad=opts.temporal_pose_sigma_rad * gap,
                                temporal_expression_sigma=opts.temporal_expression_sigma * gap)
        return opts, prev.params

    def fitted(self, person: int, frame: int, params: np.ndarray, carried: bool,
               vertices: Optional[np.ndarray] = None) -> None:
        """`person` fitted at `frame`, carried on from their previous fit or from a cold start (the first)."""
        old = self.people.get(person)
        if carried and old is not None:
            self.people[person] = PersonState(frame, params, old.fitted + 1, (old.frame, old.params), vertices)
        else:
            self.people[person] = PersonState(frame, params, 1, None, vertices)

    def failed(self, person: int) -> None:
        """No fit of `person` here: their next frame starts cold."""
        self.people.pop(person, None)
