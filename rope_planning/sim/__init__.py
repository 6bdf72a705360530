"""MuJoCo simulation of the rope tasks."""

from rope_planning.sim.mjcf_builder import build_mjcf
from rope_planning.sim.rope_env import RopeEnv, StepHealth

__all__ = ["RopeEnv", "StepHealth", "build_mjcf"]
