"""The run report: one self-contained HTML page with plots, overlays and a 3D viewer."""
from .build_report import write_report

__all__ = ["write_report"]
