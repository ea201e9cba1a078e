"""One frame of the synthetic studio: render every camera, add depth-sensor noise, back-project
the depth maps into point clouds, and keep the ground truth alongside.

Colour cameras give silhouettes (the person's visible pixels) and Lambert-shaded images; depth
sensors give noisy depth maps, clouds per sensor and one merged cloud with every sensor centre.
Per-pixel and per-point labels (scene.Label) tell person, floor, clutter and flying pixels apart.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from ..cameras.camera import Camera
from ..pointcloud.cloud import PointCloud, merge_clouds
from ..pointcloud.depth_backprojection import backproject_depth
from ..pointcloud.pixel_rays import rays_on_unit_plane
from .ground_truth import GroundTruthPerson
from .render import CameraRays, RayCaster, RenderedView
from .rig import StudioRig, dome_rig, scale_camera
from .scene import SceneMesh, SceneOptions, is_person, static_scene
from .sensor_noise import DepthNoise, apply_depth_noise


@dataclass(frozen=True)
class CaptureOptions:
    colour_scale: float = 0.25          # colour images at this fraction of the rig's size (480x270 for HD)
    colour_images: bool = True          # shaded images (silhouettes are always made)
    depth_colour: bool = True           # a colour per depth pixel, as a registered RGB-D sensor gives
    noise: DepthNoise = DepthNoise()


@dataclass
class StudioCapture:
    colour_cameras: list[Camera]        # at the rendered resolution
    depth_cameras: list[Camera]
    depth: list[np.ndarray]             # (H, W) metres, 0 = no depth
    depth_clean: list[np.ndarray]       # the same before the sensor model
    depth_labels: list[np.ndarray]      # (H, W) Label after noise (holes NONE, FLYING marked)
    clouds: list[PointCloud]            # per depth sensor, labelled, sensor centre = camera centre
    merged: PointCloud                  # all sensors, sensor_centre (S, 3) + sensor_index
    silhouettes: list[np.ndarray]       # (H, W) bool per colour camera
    colour: list[Optional[np.ndarray]]  # (H, W, 3) uint8 RGB per colour camera (None if not made)
    person: Optional[GroundTruthPerson]
    timings: dict[str, float] = field(default_factory=dict)


class Studio:
    """A rig and the static scene; pixel rays are computed once and reused for every frame."""

    def __init__(self, rig: StudioRig, scene: Sequence[SceneMesh]):
        self.rig = rig
        self.scene = list(scene)
        self._colour_cameras: dict[float, list[Camera]] = {}
        self._rays: dict[tuple, tuple[np.ndarray, CameraRays]] = {}

    @classmethod
    def default(cls, scene: SceneOptions = SceneOptions(), **dome) -> "Studio":
        """The dome rig (keyword arguments go to DomeOptions) with the floor and clutter."""
        from .rig import DomeOptions
        return cls(dome_rig(DomeOptions(**dome)), static_scene(scene))

    def colour_cameras(self, scale: float) -> list[Camera]:
        """The rig's colour cameras with images `scale` times the rig's size."""
        if scale not in self._colour_cameras:
            self._colour_cameras[scale] = [scale_camera(c, scale) for c in self.rig.colour]
        return self._colour_cameras[scale]

    def rays(self, camera: Camera) -> tuple[np.ndarray, CameraRays]:
        """(unit-plane rays for back-projection, world rays for rendering) of a camera, cached."""
        key = (camera.size, camera.K.tobytes(), camera.dist.tobytes(), camera.R.tobytes())
        if key not in self._rays:
            unit = rays_on_unit_plane(camera)
            self._rays[key] = (unit, CameraRays.of(camera, unit))
        return self._rays[key]

    def capture(self, person: Optional[GroundTruthPerson], seed: int = 0,
                options: CaptureOptions = CaptureOptions(), extra: Sequence[SceneMesh] = ()) -> StudioCapture:
        rng = np.random.default_rng([seed, 23])
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        meshes = self.scene + list(extra) + ([person.scene_mesh()] if person is not None else [])
        caster = RayCaster(meshes)
        timings["scene_build_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        views = [caster.render(cam, self.rays(cam)[1]) for cam in self.rig.depth]
        timings["depth_render_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        depth, labels, clouds = [], [], []
        for i, (cam, view) in enumerate(zip(self.rig.depth, views)):
            z, lab = apply_depth_noise(view.depth, view.cos_incidence, view.labels, options.noise, rng)
            rgb = caster.shade(view) if options.depth_colour else None
            cloud = backproject_depth(z, cam, colour=rgb, labels=lab, rays=self.rays(cam)[0], source=f"depth:{cam.name}")
            cloud.meta["sensor"] = i
            depth.append(z)
            labels.append(lab)
            clouds.append(cloud)
        merged = merge_clouds(clouds, source="studio merged")
        timings["depth_noise_and_clouds_s"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        silhouettes, colour = [], []
        colour_cameras = self.colour_cameras(options.colour_scale)
        for cam in colour_cameras:
            view = caster.render(cam, self.rays(cam)[1])
            silhouettes.append(is_person(view.labels))
            colour.append(caster.shade(view) if options.colour_images else None)
        timings["colour_render_s"] = time.perf_counter() - t0
        return StudioCapture(colour_cameras, list(self.rig.depth), depth, [v.depth for v in views], labels,
                             clouds, merged, silhouettes, colour, person, timings)

    def render(self, camera: Camera, meshes: Sequence[SceneMesh]) -> RenderedView:
        """A single clean view of arbitrary meshes (checks and pictures)."""
        return RayCaster(list(meshes)).render(camera, self.rays(camera)[1])
