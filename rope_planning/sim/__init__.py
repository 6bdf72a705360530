"""MuJoCo simulation of the rope tasks."""

from rope_planning.sim.action_sampling import action_valid, sample_valid_action, sample_valid_actions
from rope_planning.sim.mjcf_builder import build_mjcf
from rope_planning.sim.rope_env import RopeEnv, StepHealth

__all__ = ["RopeEnv", "StepHealth", "action_valid", "build_mjcf", "sample_valid_action", "sample_valid_actions"]
