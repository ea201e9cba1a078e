"""A capture's frames cut into contiguous segments fitted independently, by worker processes.

Each segment starts every person cold at its first frame and warm-starts them inside it, as one
sequential run does over the whole capture, so a segment's fits depend only on its own frames:
the files of a run are the same whatever the number of workers, for the same segments
(`workers` 2 with 50-frame segments writes exactly what `workers` 1 with 50-frame segments
writes). Without `segment_frames`, `workers` N cuts the capture into N segments of equal length.

Workers are forked processes, not threads: the C++ fit releases the GIL, but the frame loop's
Python half (the schema checks and JSON of every fit file) holds it for most of a frame's time
(docs/speed.md). Where fork is not available the segments run one after the other in this process,
with the same results.
"""
from __future__ import annotations

import math
import multiprocessing
import multiprocessing.connection
import traceback
from typing import Callable

from .people_frames import PeopleFrames

# Fits `people` into the run folder with fresh person tracks; returns (frames resumed, seconds).
SegmentFit = Callable[[PeopleFrames, str], tuple[int, float]]


def segment_bounds(frame_ids: list[int], workers: int, segment_frames: int) -> list[list[int]]:
    """The frame ids of each segment: `segment_frames` consecutive entries each, or (0) the frames
    split into `workers` runs of equal length."""
    if workers < 1:
        raise ValueError(f"workers: must be >= 1, got {workers}")
    if segment_frames < 0:
        raise ValueError(f"segment_frames: must be >= 0, got {segment_frames}")
    size = segment_frames if segment_frames > 0 else max(1, math.ceil(len(frame_ids) / workers))
    return [frame_ids[i:i + size] for i in range(0, len(frame_ids), size)]


def subset(people: PeopleFrames, frames: list[int]) -> PeopleFrames:
    return PeopleFrames({f: people.frames[f] for f in frames}, people.source, people.cameras)


def fit_segments(people: PeopleFrames, workers: int, segment_frames: int, fit_segment: SegmentFit) -> int:
    """Every segment through `fit_segment`, up to `workers` at a time; returns the frames resumed.
    Raises RuntimeError naming the segment that failed."""
    segments = segment_bounds(people.frame_ids(), workers, segment_frames)
    labels = [f"fit {k + 1}/{len(segments)}" for k in range(len(segments))]
    if workers == 1 or len(segments) == 1 or "fork" not in multiprocessing.get_all_start_methods():
        done = [fit_segment(subset(people, s), label) for s, label in zip(segments, labels)]
        return sum(d[0] for d in done)
    ctx = multiprocessing.get_context("fork")
    results: dict[int, tuple] = {}
    pending = list(range(len(segments)))
    running: dict[int, tuple] = {}
    while pending or running:
        while pending and len(running) < workers:
            k = pending.pop(0)
            receive, send = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_run_segment, args=(fit_segment, subset(people, segments[k]), labels[k], send),
                               daemon=True)
            proc.start()
            send.close()
            running[k] = (proc, receive)
        ready = multiprocessing.connection.wait([r for _, r in running.values()])
        for k in [k for k, (_, r) in running.items() if r in ready]:
            proc, receive = running.pop(k)
            try:
                results[k] = receive.recv()
            except EOFError:
                results[k] = ("error", f"the worker process stopped (exit code {proc.exitcode})")
            proc.join()
    for k in range(len(segments)):
        if results[k][0] != "ok":
            first, last = segments[k][0], segments[k][-1]
            raise RuntimeError(f"frames {first}..{last} (segment {k + 1} of {len(segments)}): {results[k][1]}")
    return sum(results[k][1] for k in results)


def _run_segment(fit_segment: SegmentFit, people: PeopleFrames, label: str, send) -> None:
    """A worker: fit one segment and send back ("ok", resumed, seconds) or ("error", message)."""
    try:
        skipped, seconds = fit_segment(people, label)
        send.send(("ok", skipped, seconds))
    except BaseException as e:  # noqa: BLE001 - everything goes back to the parent, which raises it
        send.send(("error", f"{type(e).__name__}: {e}\n{traceback.format_exc()}"))
    finally:
        send.close()

