"""Improved learner mode (``--mode improved``): placeholder docstring, see final version."""

from __future__ import annotations

from .learner import LearnerParams

IMPROVED = LearnerParams(
    mode="improved",
    reward="per_leg",
    stance_bonus=1.0,
    fall_blame_down=0.0,
    limiter_penalty=-2.5,
    short_step_penalty=-2.5,
    fall_blame_share=0.7,
    gamma_fixed=0.1,
    weight_noise_sd=0.05,
    noise_on_inactive_rules=False,
    new_rule_weights="stance",
    new_rule_weight=0.05,
    winner_take_all=True,
    quantise_input=True,
    new_rule_below=0.999999,
    centre_noise_sd=0.0,
    converge_legs_fraction=0.98,
)
