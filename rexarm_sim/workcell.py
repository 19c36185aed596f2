"""Work-cell facts shared by the twin, perception and planning. Each defined once, here.

Sources: seed report sections II and V; shared/REFERENCE.md section 3.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "BOARD_SIZE_M",
    "BOARD_RGB",
    "BOARD_TAGS",
    "BOARD_TAG_SIZE_M",
    "BLOCK_SIZE_M",
    "BLOCK_MASS_KG",
    "BLOCK_COLOURS",
    "COLOUR_NAMES",
    "REACH_MIN_M",
    "REACH_MAX_M",
    "POCKET_CLEARANCE_M",
    "POCKET_WALL_M",
    "POCKET_HEIGHT_M",
    "POCKET_OUTER_HALF_M",
    "CHESSBOARD_SQUARES",
    "CHESSBOARD_SQUARE_M",
    "MODELS_DIR",
    "SCENE_XML",
    "ROBOT_XML",
    "ROBOT_URDF",
    "TWIN_CALIBRATION",
    "HW_CALIBRATION",
]

#: White board side [m]; the arm base sits at its centre (course handout).
BOARD_SIZE_M = 0.608
#: Cube side [m], measured by the seed team (the handout's nominal is 1.5 in = 38.1 mm).
BLOCK_SIZE_M = 0.0376
#: Cube mass [kg]: 37.6 mm hardwood cube at an assumed 650 kg/m^3 [infer].
BLOCK_MASS_KG = 650.0 * BLOCK_SIZE_M**3

#: Median RGB of the real blocks in a course Kinect image (REFERENCE.md section 3), in the
#: order the competition lines them up. The twin's block colours are tuned to render near these.
BLOCK_COLOURS: dict[str, tuple[int, int, int]] = {
    "black": (31, 26, 27),
    "red": (143, 34, 43),
    "orange": (199, 89, 16),
    "yellow": (246, 197, 9),
    "green": (102, 126, 101),
    "blue": (84, 97, 148),
    "violet": (132, 83, 116),
    "pink": (202, 53, 93),
}
COLOUR_NAMES: tuple[str, ...] = tuple(BLOCK_COLOURS)
#: Median RGB of the bare board in the same image.
BOARD_RGB: tuple[int, int, int] = (244, 239, 240)

#: Course reach rule: blocks start 60 mm to 300 mm from the base centre.
REACH_MIN_M = 0.060
REACH_MAX_M = 0.300

#: Fixture pocket (wacky pick n' place): clearance around the cube, wall thickness and height
#: [m] [interpretation: the handout gives no drawing; a low pocket that holds a cube at a set yaw].
POCKET_CLEARANCE_M = 0.002
POCKET_WALL_M = 0.003
POCKET_HEIGHT_M = 0.010
POCKET_OUTER_HALF_M = BLOCK_SIZE_M / 2 + POCKET_CLEARANCE_M + POCKET_WALL_M

#: AprilTag 36h11 fiducials printed on the board: id -> centre (x, y) [m], black square side.
#: Near the corners, outside the 300 mm reach circle, so blocks never cover them.
BOARD_TAG_SIZE_M = 0.080
BOARD_TAGS: dict[int, tuple[float, float]] = {
    0: (-0.254, -0.254),
    1: (0.254, -0.254),
    2: (0.254, 0.254),
    3: (-0.254, 0.254),
}

#: Calibration chessboard: squares (columns, rows) and square side [m] (9 x 6 inner corners).
CHESSBOARD_SQUARES = (10, 7)
CHESSBOARD_SQUARE_M = 0.030

#: models/ at the repository root (the package is installed editable from the checkout).
MODELS_DIR = Path(__file__).resolve().parents[1] / "models"
SCENE_XML = MODELS_DIR / "rexarm" / "scene.xml"
ROBOT_XML = MODELS_DIR / "rexarm" / "rexarm.xml"
ROBOT_URDF = MODELS_DIR / "rexarm" / "rexarm.urdf"
#: Calibration of the twin's Kinect (written by `rexarm calibrate`, checked by the tests).
TWIN_CALIBRATION = MODELS_DIR / "rexarm" / "twin_calibration.toml"
#: Calibration of the real robot's Kinect.
HW_CALIBRATION = MODELS_DIR.parent / "hw" / "calibration" / "kinect.toml"
