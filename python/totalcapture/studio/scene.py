"""What stands in the studio besides the person: a tiled floor at z = 0 and seeded clutter boxes
(they show up in depth and colour but are not the person), plus the per-pixel / per-point labels
that tell them apart.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import trimesh


class Label(IntEnum):
    """What a pixel or a point shows. 0 is "nothing" (no surface, or a hole)."""
    NONE = 0
    SKIN = 1
    CLOTHES = 2
    HAIR = 3
    FLOOR = 4
    CLUTTER = 5
    FLYING = 6          # a depth sensor's mixed pixel at an edge: on no surface at all
    WALL = 7


PERSON_LABELS = (Label.SKIN, Label.CLOTHES, Label.HAIR)


def is_person(labels: np.ndarray) -> np.ndarray:
    """Boolean mask of the labels that belong to the person."""
    return np.isin(labels, np.array(PERSON_LABELS, dtype=np.int32))


@dataclass
class SceneMesh:
    """A triangle mesh with, per face, what it is and its albedo colour."""
    name: str
    vertices: np.ndarray      # (V, 3) metres
    faces: np.ndarray         # (F, 3)
    labels: np.ndarray        # (F,) Label values
    colours: np.ndarray       # (F, 3) uint8 RGB albedo

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int32)
        n = len(self.faces)
        self.labels = np.broadcast_to(np.asarray(self.labels, dtype=np.int32), (n,)).copy()
        self.colours = np.broadcast_to(np.asarray(self.colours, dtype=np.uint8), (n, 3)).copy()


@dataclass(frozen=True)
class SceneOptions:
    seed: int = 0
    floor_size_m: float = 10.0
    tile_m: float = 0.5
    n_boxes: int = 6
    box_ring_m: tuple[float, float] = (0.9, 1.9)     # box centres this far from the studio centre
    box_extent_m: tuple[float, float] = (0.2, 0.6)   # width / depth range
    box_height_m: tuple[float, float] = (0.15, 0.7)


FLOOR_COLOURS = ((150, 150, 155), (110, 110, 118))
BOX_COLOURS = ((176, 120, 70), (70, 110, 160), (190, 180, 90), (90, 150, 90), (160, 80, 90), (130, 130, 130))


def floor_mesh(size_m: float = 10.0, tile_m: float = 0.5) -> SceneMesh:
    """A square floor at z = 0 centred on the origin, two-coloured tiles (something to see)."""
    n = max(1, int(round(size_m / tile_m)))
    g = np.linspace(-size_m / 2, size_m / 2, n + 1)
    xx, yy = np.meshgrid(g, g, indexing="ij")
    verts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    b, c, d = a + (n + 1), a + (n + 2), a + 1
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])   # normals +Z
    tile = np.concatenate([(i + j).ravel() % 2] * 2)
    return SceneMesh("floor", verts, faces, Label.FLOOR, np.array(FLOOR_COLOURS, np.uint8)[tile])


def clutter_boxes(options: SceneOptions = SceneOptions()) -> list[SceneMesh]:
    """Boxes standing on the floor around the capture area, turned at random, not overlapping."""
    rng = np.random.default_rng([options.seed, 11])
    boxes, placed = [], []
    tries = 0
    while len(boxes) < options.n_boxes and tries < 1000:
        tries += 1
        w, d = rng.uniform(*options.box_extent_m, size=2)
        h = rng.uniform(*options.box_height_m)
        r = rng.uniform(*options.box_ring_m)
        az = rng.uniform(0, 2 * np.pi)
        centre = np.array([r * np.cos(az), r * np.sin(az)])
        radius = 0.5 * np.hypot(w, d)
        if any(np.linalg.norm(centre - c) < radius + rc + 0.1 for c, rc in placed):
            continue
        placed.append((centre, radius))
        m = trimesh.creation.box(extents=(w, d, h))
        yaw = rng.uniform(0, np.pi)
        rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1.0]])
        v = np.asarray(m.vertices) @ rot.T + np.array([centre[0], centre[1], h / 2])
        colour = BOX_COLOURS[int(rng.integers(len(BOX_COLOURS)))]
        boxes.append(SceneMesh(f"box_{len(boxes)}", v, np.asarray(m.faces), Label.CLUTTER, colour))
    return boxes


WALL_COLOUR = (178, 172, 160)


def room_walls(half_width_m: float = 4.5, height_m: float = 5.0, cell_m: float = 0.5) -> SceneMesh:
    """Four walls standing on the floor around the centre (|x|, |y| = half_width), facing inwards,
    split into cells of about `cell_m` so no triangle is much larger than a floor tile."""
    n = max(1, int(round(2 * half_width_m / cell_m)))
    m = max(1, int(round(height_m / cell_m)))
    s, z = np.meshgrid(np.linspace(-half_width_m, half_width_m, n + 1), np.linspace(0.0, height_m, m + 1),
                       indexing="ij")
    i, j = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a = (i * (m + 1) + j).ravel()
    quad = np.concatenate([np.stack([a, a + m + 1, a + m + 2], 1), np.stack([a, a + m + 2, a + 1], 1)])
    verts, faces = [], []
    for k, (ax, sign) in enumerate(((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0))):
        v = np.zeros((s.size, 3))
        v[:, ax] = sign * half_width_m
        v[:, 1 - ax] = s.ravel()
        v[:, 2] = z.ravel()
        verts.append(v)
        faces.append(quad + k * s.size)
    return SceneMesh("walls", np.concatenate(verts), np.concatenate(faces), Label.WALL, WALL_COLOUR)


def static_scene(options: SceneOptions = SceneOptions()) -> list[SceneMesh]:
    """Floor and clutter, the same for every frame of a capture."""
    return [floor_mesh(options.floor_size_m, options.tile_m)] + clutter_boxes(options)
