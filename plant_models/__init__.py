"""The simplified static-stability hexapod model of the seed paper (section 2), able to turn.

Pure standard-library Python: the same module runs in-process for training and inside
``HexapodPlant.fmu``.
"""

from .hexapod import HALF_WIDTH, LEG_NAMES, HexapodPlant, PlantError, StepResult, advance_pose, centre_line_trace

__all__ = ["HALF_WIDTH", "LEG_NAMES", "HexapodPlant", "PlantError", "StepResult", "advance_pose", "centre_line_trace"]
