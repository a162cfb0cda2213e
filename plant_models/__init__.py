"""The simplified static-stability hexapod model of the seed paper (section 2).

Pure standard-library Python: the same module runs in-process for training and inside
``HexapodPlant.fmu`` (DESIGN section 6).
"""

from .hexapod import LEG_NAMES, HexapodPlant, PlantError, StepResult, centre_line_trace

__all__ = ["LEG_NAMES", "HexapodPlant", "PlantError", "StepResult", "centre_line_trace"]
