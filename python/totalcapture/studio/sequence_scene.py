"""What a rendered sequence shows: the dressed person with a pattern on skin and every garment,
and a static textured room (tiled floor, walls, clutter boxes)."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .ground_truth import DressedPerson
from .scene import Label, SceneMesh, SceneOptions, clutter_boxes, floor_mesh, room_walls
from .textured_render import TexturedMesh, TexturedScene, static_textured
from .texture import SurfacePattern



def contrasting(colour: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A print colour that stands out from `colour`: much darker on light cloth, much lighter on
    dark cloth, tinted at random."""
    tint = rng.uniform(0.7, 1.0, size=3)
    if colour @ np.array([0.299, 0.587, 0.114]) > 110:
        return colour * 0.3 * tint
    return np.clip(colour * 0.3 + 200.0 * tint, 0, 255)


@dataclass(frozen=True)
class SequenceLook:
    """The patterns: wavelengths are those of the coarsest octave (each further octave halves it)."""
    skin_wavelength_m: float = 0.1
    skin_octaves: int = 3              # down to 2.5 cm: about 4 pixels at 3 m in 640x480
    skin_dark: float = 0.5             # the skin's blotches: its colour x this
    cloth_wavelength_m: float = 0.16
    hair_wavelength_m: float = 0.08
    octaves: int = 4
    floor_wavelength_m: float = 0.4
    wall_wavelength_m: float = 0.6
    box_wavelength_m: float = 0.25
    walls_half_width_m: float = 4.5
    walls_height_m: float = 5.0        # no camera of the ring sees over them


def person_patterns(person: DressedPerson, seed: int, look: SequenceLook) -> tuple[list[SurfacePattern], np.ndarray,
                                                                                   np.ndarray]:
    """(patterns, (F,) pattern of each face, (F, 3) second colour or NaN) over the person's faces:
    pattern 0 the skin, then one per garment, each garment printed in a second colour."""
    rng = np.random.default_rng([seed, 53])
    pats = [SurfacePattern(seed=seed * 7 + 1, wavelength_m=look.skin_wavelength_m, octaves=look.skin_octaves,
                           dark=look.skin_dark)]
    n_skin = len(person.model.faces)
    face_pattern = np.zeros(len(person.faces), dtype=np.int32)
    second = np.full((len(person.faces), 3), np.nan)
    start = n_skin
    for k, g in enumerate(person.garments):
        hair = g.label == Label.HAIR
        pats.append(SurfacePattern(seed=seed * 7 + 2 + k, octaves=look.octaves, dark=0.55,
                                   wavelength_m=look.hair_wavelength_m if hair else look.cloth_wavelength_m))
        end = start + len(g.faces)
        face_pattern[start:end] = k + 1
        if not hair:
            second[start:end] = contrasting(np.asarray(g.colour, dtype=np.float64), rng)
        start = end
    return pats, face_pattern, second


class PersonLook:
    """The person's textured mesh at any pose: patterns fixed, vertices per frame."""

    def __init__(self, person: DressedPerson, seed: int, look: SequenceLook = SequenceLook()):
        self.person = person
        self.patterns, face_pattern, second = person_patterns(person, seed, look)
        keep = ~person.covered
        self.face_pattern = face_pattern[keep]
        self.second = second[keep]
        self.face_joints = person.face_joints[keep]      # the body part of each face shown

    def scene(self, vertices: np.ndarray) -> TexturedScene:
        p = self.person
        keep = ~p.covered
        mesh = SceneMesh("person", vertices, p.faces[keep], p.face_labels[keep], p.face_colours[keep])
        return TexturedScene([TexturedMesh(mesh, p.rest_surface, self.patterns, self.face_pattern, self.second)])


def room_scene(scene: SceneOptions, look: SequenceLook = SequenceLook()) -> TexturedScene:
    """Floor, walls and clutter, each with a pattern of its own at its world position."""
    s = scene.seed
    meshes = [static_textured(floor_mesh(scene.floor_size_m, scene.tile_m),
                              SurfacePattern(seed=s * 7 + 101, wavelength_m=look.floor_wavelength_m, dark=0.6)),
              static_textured(room_walls(look.walls_half_width_m, look.walls_height_m),
                              SurfacePattern(seed=s * 7 + 102, wavelength_m=look.wall_wavelength_m, dark=0.7))]
    for i, box in enumerate(clutter_boxes(scene)):
        meshes.append(static_textured(box, SurfacePattern(seed=s * 7 + 103 + i, wavelength_m=look.box_wavelength_m,
                                                          dark=0.5)))
    return TexturedScene(meshes)


def no_garments(person: DressedPerson) -> DressedPerson:
    """The same person without clothes or hair (skin only, every skin face shown)."""
    n = len(person.model.faces)
    return replace(person, garments=[], faces=person.faces[:n], face_labels=person.face_labels[:n],
                   face_colours=person.face_colours[:n], covered=np.zeros(n, dtype=bool),
                   rest_surface=person.rest_surface[:person.model.num_vertices], face_joints=person.face_joints[:n],
                   meta={**person.meta, "garments": {}})


def on_basis(person: DressedPerson) -> DressedPerson:
    """The same person with no shape outside the model's bases (the skin is model.forward)."""
    return replace(person, residual=np.zeros_like(person.residual), meta={**person.meta, "off_basis": False})
