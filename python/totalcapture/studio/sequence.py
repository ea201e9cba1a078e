"""Rendered synthetic sequences: ground truth for tracking.

    render_sequence(model, "seq/", frames=300, cameras=4, seed=0)

One studio person (identity, off-basis shape and clothes as studio.ground_truth draws them)
moves smoothly (synthetic.motion) in a textured room; a ring of cameras films them
(textured_render: patterns that move with the surface, so optical flow has something to follow),
and a detector's view of each frame is written as OpenPose JSON. The folder reads like a real
capture (pose2sim's layout):

    seq/sequence.json                      manifest (data_schema/sequence.schema.json), written last
    seq/calibration.json                   the cameras (io/calibration.py, our format)
    seq/ground_truth.npz                   parameters per frame and more (io/sequence_file.py)
    seq/pose/cam01_json/cam01_000000000000_keypoints.json    OpenPose JSON per camera and frame
    seq/videos/cam01.mp4                   one video per camera (named like the cameras)
    seq/images/cam01/000000.png            the frames (kept with keep_images, else removed at the end)

Resumable: each frame's images, detections and truth are written whole (temporary file, then
rename) and a restarted render skips the frames it finds complete; the videos, the ground truth
file and the manifest are made once every frame is. The same seed and options give the same
files, byte for byte (the videos as far as the encoder is deterministic).
"""
from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..cameras.camera import Camera
from ..model.keypoint_regressors import keypoint_regressors, regress
from ..io.atomic_file import atomic_path
from ..io.calibration import write_calibration_json
from ..io.detections_openpose import BODY_LAYOUTS, normalise_layout, openpose_file_path, write_openpose_json
from ..io.sequence_file import GROUND_TRUTH, MANIFEST, SEQUENCE_VERSION, FORMAT, file_digest, write_ground_truth, \
    write_manifest
from ..model.frank_model import FrankModel
from ..synthetic.motion import Motion, MotionOptions, make_motion
from .ground_truth import DressedPerson, PersonOptions, dress_person
from .render import CameraRays
from .rig import RingOptions, ring_rig, scale_camera
from .scene import SceneOptions
from .sequence_detections import DetectionOptions, Occluders, OcclusionRule, detect_frame, occlusion_rule
from .sequence_scene import PersonLook, SequenceLook, no_garments, on_basis, room_scene
from .textured_render import CompositeView, Lighting, TexturedScene, background_view, composite

WORK = ".partial"                 # per-frame truth and the run's fingerprint, until the end
CALIBRATION = "calibration.json"
DETECTIONS = "pose"
VIDEOS = "videos"
IMAGES = "images"


@dataclass(frozen=True)
class SequenceOptions:
    """How a sequence looks and is detected (what is rendered: render_sequence's arguments)."""
    motion: MotionOptions = MotionOptions()
    person: PersonOptions = PersonOptions()
    clothes: bool = True                  # the studio's garments and hair; False: skin only
    off_basis: bool = True                # the studio's shape outside the model's bases; False: none
    detections: DetectionOptions = DetectionOptions()
    body_layout: str = "BODY_25"          # the OpenPose body layout written (BODY_25 or BODY_25B)
    image_noise: float = 1.5              # sd of the sensor noise, grey levels
    supersample: int = 1                  # rays per pixel side (2: 4 rays per pixel, box-filtered)
    videos: bool = True
    codec: str = "mp4v"
    keep_images: bool = False
    look: SequenceLook = SequenceLook()
    lighting: Lighting = Lighting()
    scene: SceneOptions = SceneOptions()
    ring: RingOptions = RingOptions()     # n, size and seed are render_sequence's

    def __post_init__(self) -> None:
        object.__setattr__(self, "body_layout", normalise_layout(self.body_layout))   # body25 = BODY_25
        if self.supersample < 1:
            raise ValueError(f"supersample: must be >= 1, got {self.supersample}")
        if self.image_noise < 0:
            raise ValueError(f"image_noise: must be >= 0, got {self.image_noise}")
        if len(self.codec) != 4:
            raise ValueError(f"codec: expected a four-character code such as 'mp4v', got {self.codec!r}")
        body = BODY_LAYOUTS[normalise_layout(self.body_layout)][0]
        if body not in self.detections.conventions:
            raise ValueError(f"detections.conventions: must hold {body}, the body of layout {self.body_layout}")


def _plain(v: Any) -> Any:
    """Options as JSON values."""
    if hasattr(v, "__dataclass_fields__"):
        return {k: _plain(x) for k, x in asdict(v).items()}
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, float) and not np.isfinite(v):
        return None
    return v


@dataclass
class SequenceRender:
    manifest: dict                     # sequence.json as written
    timings: dict[str, float]          # this run's (not in the manifest, which a seed fixes)
    frames_rendered: int               # by this run (the others were there already)


@dataclass
class _Setup:
    """Everything a frame's render needs, made once per run."""
    model: FrankModel
    person: DressedPerson
    motion: Motion
    cameras: list[Camera]              # as calibrated (and detected)
    render_cameras: list[Camera]       # at the render resolution (supersampled)
    rays: list[CameraRays]
    backgrounds: list[CompositeView]
    look: PersonLook
    room: TexturedScene
    regressors: dict
    rules: dict[str, OcclusionRule]
    timings: dict[str, float] = field(default_factory=dict)


class _Progress:
    """A bar with an ETA on stderr: redrawn in place on a terminal, a line every few seconds otherwise."""

    def __init__(self, total: int, enabled: bool):
        self.total, self.enabled = total, enabled
        self.tty = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self.last = -1e9
        self.done = self.skipped = 0

    def step(self, skipped: bool) -> None:
        if skipped:
            self.skipped += 1
        else:
            self.done += 1
        now = time.perf_counter()
        n = self.done + self.skipped
        if not self.enabled or (now - self.last < (0.2 if self.tty else 5.0) and n < self.total):
            return
        self.last = now
        rate = (now - self.t0) / self.done if self.done else 0.0
        eta = rate * (self.total - n)
        bar = "#" * int(30 * n / self.total)
        line = (f"[{bar:<30}] {n}/{self.total} frames, {rate:.2f} s/frame, ETA {int(eta // 60)}:{int(eta % 60):02d}"
                + (f" ({self.skipped} already done)" if self.skipped else ""))
        print(("\r" + line) if self.tty else line, end="" if self.tty and n < self.total else "\n",
              file=sys.stderr, flush=True)

    def say(self, message: str) -> None:
        if self.enabled:
            print(message, file=sys.stderr, flush=True)


def _fingerprint(model: FrankModel, what: dict, options: SequenceOptions) -> str:
    key = {"model": file_digest(model.metadata["path"]) if model.metadata.get("path") else "", "what": what,
           "options": _plain(options), "version": list(SEQUENCE_VERSION)}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def _prepare_folder(out: Path, fingerprint: str, restart: bool) -> bool:
    """True when `out` already holds this very sequence, finished. A folder holding another
    sequence (finished or not) is cleared when `restart`, refused otherwise."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"out_dir {out}: exists and is not a folder")
    marks = [out / MANIFEST, out / WORK / "run.json"]
    old = None
    for m in marks:
        if m.is_file():
            try:
                old = json.loads(m.read_text(encoding="utf-8")).get("fingerprint")
            except (OSError, ValueError):
                old = None
            break
    if old == fingerprint and (out / MANIFEST).is_file():
        return True
    if any(m.exists() for m in marks) and old != fingerprint:
        if not restart:
            raise ValueError(f"out_dir {out}: holds another sequence (other model, arguments or options); "
                             "restart it (restart=True) or choose another folder")
        for sub in (WORK, DETECTIONS, VIDEOS, IMAGES):
            shutil.rmtree(out / sub, ignore_errors=True)
        for f in (MANIFEST, CALIBRATION, GROUND_TRUTH):
            (out / f).unlink(missing_ok=True)
    _remove_temporaries(out)
    (out / WORK).mkdir(parents=True, exist_ok=True)
    return False


def _remove_temporaries(out: Path) -> None:
    """Temporary files a killed render left (io.atomic_file names them <name>.<random>.tmp<suffix>):
    readers that take every *.json or *.mp4 of a folder would trip over them."""
    if not out.is_dir():
        return
    for p in out.rglob("*.tmp*"):
        if p.is_file() and ".tmp" in p.name and p.name.count(".") >= 2:
            p.unlink()


def _setup(model: FrankModel, ctx, frames: int, cameras: int, seed: int, size: tuple[int, int],
           o: SequenceOptions, progress: _Progress) -> _Setup:
    t0 = time.perf_counter()
    person = dress_person(model, ctx, seed, o.person)
    person = person if o.clothes else no_garments(person)
    person = person if o.off_basis else on_basis(person)
    t1 = time.perf_counter()
    progress.say(f"person of seed {seed} dressed ({', '.join(g.name for g in person.garments) or 'no garments'}); "
                 f"making {frames} frames of motion")
    motion = make_motion(model, frames, seed, person.identity, o.motion, lowest=person.lowest)
    t2 = time.perf_counter()
    cams = ring_rig(replace(o.ring, n=cameras, size=tuple(size), seed=seed))
    render_cams = [scale_camera(c, float(o.supersample)) for c in cams]
    rays = [CameraRays.of(c) for c in render_cams]
    room = room_scene(replace(o.scene, seed=seed), o.look)
    backgrounds = [background_view(room, c, r) for c, r in zip(render_cams, rays)]
    t3 = time.perf_counter()
    body = model.parts["body"]
    rules = {c: occlusion_rule(c, body.joint_names, body.parents, o.detections) for c in o.detections.conventions}
    return _Setup(model, person, motion, cams, render_cams, rays, backgrounds, PersonLook(person, seed, o.look), room,
                  keypoint_regressors(model), rules,
                  {"person_s": t1 - t0, "motion_s": t2 - t1, "background_s": t3 - t2})


def _image_path(out: Path, camera: str, frame: int) -> Path:
    return out / IMAGES / camera / f"{frame:06d}.png"


def _truth_path(out: Path, frame: int) -> Path:
    return out / WORK / f"truth_{frame:06d}.npz"


def _frame_done(out: Path, s: _Setup, frame: int) -> bool:
    if not _truth_path(out, frame).is_file():
        return False
    return all(_image_path(out, c.name, frame).is_file() and openpose_file_path(out / DETECTIONS, c.name, frame).is_file()
               for c in s.cameras)


def _finish_image(view: CompositeView, size: tuple[int, int], noise: float, rng: np.random.Generator) -> np.ndarray:
    """(H, W, 3) uint8 RGB: box-filtered to `size`, sensor noise, rounded."""
    rgb = view.rgb.astype(np.float32)
    if rgb.shape[1] != size[0] or rgb.shape[0] != size[1]:
        rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
    if noise > 0:
        rgb = rgb + rng.normal(scale=noise, size=rgb.shape).astype(np.float32)
    return np.clip(rgb + 0.5, 0, 255).astype(np.uint8)


def _write_png(path: Path, rgb: np.ndarray) -> None:
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1]):
            raise OSError(f"{path}: the image could not be written")


def render_frame(s: _Setup, index: int, seed: int, o: SequenceOptions) -> tuple[list[np.ndarray], Any, dict]:
    """(images per camera, detections, truth arrays) of frame index `index`."""
    t0, c0 = time.perf_counter(), time.process_time()
    x = s.motion.params[index]
    skin, _, vertices = s.person.surfaces(x)
    keypoints = {c: regress(s.regressors[c], skin) for c in o.detections.conventions}
    scene = s.look.scene(vertices)
    t1, c1 = time.perf_counter(), time.process_time()
    images = []
    for k, (cam, rcam, rays, bg) in enumerate(zip(s.cameras, s.render_cameras, s.rays, s.backgrounds)):
        view = composite(bg, scene, rcam, rays, vertices)
        images.append(_finish_image(view, cam.size, o.image_noise, np.random.default_rng([seed, 61, index, k])))
    t2, c2 = time.perf_counter(), time.process_time()
    occluders = Occluders(scene.caster, s.look.face_joints, s.room.caster)
    det = detect_frame(s.cameras, keypoints, occluders, s.rules, np.random.default_rng([seed, 60, index]), o.detections)
    t3, c3 = time.perf_counter(), time.process_time()
    for key, dt in (("pose_s", t1 - t0), ("render_s", t2 - t1), ("detections_s", t3 - t2),
                    ("pose_cpu_s", c1 - c0), ("render_cpu_s", c2 - c1), ("detections_cpu_s", c3 - c2)):
        s.timings[key] = s.timings.get(key, 0.0) + dt
    truth = {f"keypoints_{c}": keypoints[c] for c in o.detections.conventions}
    truth.update({f"visible_{c}": det.visible[c] for c in o.detections.conventions})
    truth.update({f"detected_{c}": det.detected[c] for c in o.detections.conventions})
    return images, det, truth


def _write_frame(out: Path, s: _Setup, frame: int, images, det, truth: dict, o: SequenceOptions) -> None:
    for cam, rgb in zip(s.cameras, images):
        _write_png(_image_path(out, cam.name, frame), rgb)
        write_openpose_json(openpose_file_path(out / DETECTIONS, cam.name, frame), det.people[cam.name], o.body_layout)
    with atomic_path(_truth_path(out, frame)) as tmp:      # last: it marks the frame done
        np.savez(tmp, **truth)


def _gather_truth(out: Path, s: _Setup, frames: int, o: SequenceOptions) -> dict[str, np.ndarray]:
    per_frame = []
    for f in range(frames):
        with np.load(_truth_path(out, f)) as d:
            per_frame.append({k: d[k] for k in d.files})
    arrays = {"frames": np.arange(frames, dtype=np.int64), "params": s.motion.params,
              "residual": s.person.residual}
    for k in per_frame[0]:
        arrays[k] = np.stack([p[k] for p in per_frame])
    return arrays


def write_videos(out: Path, cameras: list[Camera], frames: int, fps: float, codec: str) -> None:
    """videos/<camera>.mp4 from the image folders, each written whole."""
    for cam in cameras:
        path = out / VIDEOS / f"{cam.name}.mp4"
        with atomic_path(path) as tmp:
            writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*codec), fps, cam.size)
            if not writer.isOpened():
                raise RuntimeError(f"{path}: OpenCV cannot write {codec!r} video here")
            try:
                for f in range(frames):
                    image = cv2.imread(str(_image_path(out, cam.name, f)))
                    if image is None:
                        raise OSError(f"{_image_path(out, cam.name, f)}: cannot read the rendered frame")
                    writer.write(image)
            finally:
                writer.release()


def _manifest(s: _Setup, what: dict, o: SequenceOptions, fingerprint: str) -> dict:
    model = s.model
    det = o.detections
    x0 = s.motion.params[0]
    skin, posed = s.person.skin(x0)
    gap = np.linalg.norm(skin - posed, axis=1)
    return {
        "format": FORMAT, "format_version": list(SEQUENCE_VERSION), "units": "metre",
        "fingerprint": fingerprint, "frames": what["frames"], "fps": s.motion.fps, "seed": what["seed"],
        "cameras": [c.name for c in s.cameras], "image_size": list(what["size"]),
        "model": {"path": str(model.metadata.get("path", "")),
                  "sha256_16": file_digest(model.metadata["path"]) if model.metadata.get("path") else "",
                  "num_params": model.num_params, "num_vertices": model.num_vertices,
                  "parameter_blocks": [{"name": b["name"], "offset": b["offset"], "size": b["size"]}
                                       for b in model.blocks]},
        "files": {"calibration": CALIBRATION, "detections": DETECTIONS, "ground_truth": GROUND_TRUTH,
                  "videos": VIDEOS if o.videos else None, "images": IMAGES if o.keep_images or not o.videos else None},
        "detections": {"layout": normalise_layout(o.body_layout), **_plain(det), "conventions": list(det.conventions),
                       "person_id": -1},
        "person": {"seed": what["seed"], "garments": [g.name for g in s.person.garments], "clothes": o.clothes,
                   "off_basis": o.off_basis, "off_basis_mm_frame0": {"rms": float(np.sqrt((gap ** 2).mean()) * 1e3),
                                                                   "max": float(gap.max() * 1e3)},
                   "phenotype": s.person.meta.get("phenotype", {}), "options": _plain(o.person)},
        "motion": {**_plain(o.motion), "knots": len(s.motion.knots), **s.motion.meta},
        "render": {"supersample": o.supersample, "image_noise": o.image_noise, "codec": o.codec,
                   "lighting": _plain(o.lighting), "look": _plain(o.look),
                   "scene": _plain(replace(o.scene, seed=what["seed"]))},
    }


def render_sequence(model: FrankModel, out_dir: str | Path, frames: int = 300, cameras: int = 4, seed: int = 0,
                    size: tuple[int, int] = (640, 480), fps: float = 30.0,
                    options: SequenceOptions = SequenceOptions(), ctx=None, progress: bool = False,
                    restart: bool = False) -> SequenceRender:
    """Render a sequence into `out_dir` (see the module doc). A folder
    holding the same sequence, finished, is left as it is; unfinished, its render goes on
    from the frames it has. `ctx`: an AssetContext (default: the MakeHuman assets, as for
    model build)."""
    if frames < 1 or cameras < 1:
        raise ValueError(f"frames and cameras: must be >= 1, got {frames}, {cameras}")
    o = replace(options, motion=replace(options.motion, fps=float(fps)))
    what = {"frames": int(frames), "cameras": int(cameras), "seed": int(seed), "size": [int(size[0]), int(size[1])]}
    out = Path(out_dir)
    fingerprint = _fingerprint(model, what, o)
    if _prepare_folder(out, fingerprint, restart):
        return SequenceRender(json.loads((out / MANIFEST).read_text(encoding="utf-8")), {}, 0)
    (out / WORK / "run.json").write_text(json.dumps({"fingerprint": fingerprint, **what}), encoding="utf-8")
    if ctx is None:
        from ..assets.source import open_assets
        from ..model.builder.asset_context import AssetContext
        ctx = AssetContext(open_assets())
    bar = _Progress(frames, progress)
    s = _setup(model, ctx, frames, cameras, seed, tuple(size), o, bar)
    write_calibration_json(out / CALIBRATION, s.cameras, source=f"totalcapture studio sequence, seed {seed}")
    bar.t0 = time.perf_counter()
    for f in range(frames):
        if _frame_done(out, s, f):
            bar.step(skipped=True)
            continue
        images, det, truth = render_frame(s, f, seed, o)
        _write_frame(out, s, f, images, det, truth, o)
        bar.step(skipped=False)
    rendered = bar.done
    t0 = time.perf_counter()
    write_ground_truth(out, _gather_truth(out, s, frames, o))
    if o.videos:
        bar.say(f"writing {cameras} videos")
        write_videos(out, s.cameras, frames, s.motion.fps, o.codec)
    timings = dict(s.timings)
    timings["frames_rendered_this_run"] = rendered
    if rendered:      # wall time, and CPU time (the machine may be shared)
        for k in ("pose_s", "render_s", "detections_s", "pose_cpu_s", "render_cpu_s", "detections_cpu_s"):
            timings[k[:-2] + "_s_per_frame"] = timings.pop(k) / rendered
        timings["render_s_per_camera_frame"] = timings["render_s_per_frame"] / cameras
        timings["render_cpu_s_per_camera_frame"] = timings["render_cpu_s_per_frame"] / cameras
    timings["finish_s"] = time.perf_counter() - t0
    write_manifest(out, _manifest(s, what, o, fingerprint))
    if o.videos and not o.keep_images:
        shutil.rmtree(out / IMAGES, ignore_errors=True)
    shutil.rmtree(out / WORK, ignore_errors=True)
    bar.say(f"sequence in {out} ({MANIFEST})")
    return SequenceRender(json.loads((out / MANIFEST).read_text(encoding="utf-8")), timings, rendered)
