"""A synthetic capture studio: a dome of colour cameras and depth sensors, a floor and clutter,
a ground-truth person harder than the model, ray-cast depth, silhouettes, colour and clouds;
rendered sequences of a moving person (textured videos, detections, ground truth) for tracking."""
from .capture import CaptureOptions, Studio, StudioCapture
from .rig import DomeOptions, StudioRig, dome_rig, look_at, scale_camera
from .scene import PERSON_LABELS, Label, SceneMesh, SceneOptions, is_person, static_scene
from .sensor_noise import DepthNoise
from .sequence import SequenceOptions, SequenceRender, render_sequence

__all__ = ["CaptureOptions", "Studio", "StudioCapture", "DomeOptions", "StudioRig", "dome_rig", "look_at",
           "scale_camera", "PERSON_LABELS", "Label", "SceneMesh", "SceneOptions", "is_person", "static_scene",
           "DepthNoise", "SequenceOptions", "SequenceRender", "render_sequence"]
