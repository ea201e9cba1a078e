"""Cameras and 2D detections: the types every calibration and detection reader returns."""
from .camera import Camera, cameras_by_name
from .detections import DetectionSequence, Person2D

__all__ = ["Camera", "cameras_by_name", "DetectionSequence", "Person2D"]
