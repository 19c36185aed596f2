"""Perception: calibration, registration, block detection and colour."""

from .calibration import Calibration
from .calibration_file import load_calibration, save_calibration
from .detect import BlockDetector, Detection

__all__ = ["BlockDetector", "Calibration", "Detection", "load_calibration", "save_calibration"]
