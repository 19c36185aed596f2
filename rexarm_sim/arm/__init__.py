"""Arm backends behind one interface; pick one by name with make_arm()."""

from .base import Arm, Feedback, backend_names, make_arm, make_twin_arm, register_backend

__all__ = ["Arm", "Feedback", "backend_names", "make_arm", "make_twin_arm", "register_backend"]
