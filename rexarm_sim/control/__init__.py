"""Controllers that drive an Arm: trajectory following, skills, the slide, and the state machine
that runs an event (state_machine.py), carrying out each action through its executor (executors.py)."""

from .follow import TrackingReport, execute_waypoints, follow, move_to

__all__ = ["TrackingReport", "execute_waypoints", "follow", "move_to"]
