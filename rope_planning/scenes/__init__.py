"""Scenes: obstacles, start state and goal; generated from a seed, stored as JSON."""

from rope_planning.scenes.scene import Scene, SceneError
from rope_planning.scenes.scene_generator import SCENE_KINDS, generate_scene

__all__ = ["SCENE_KINDS", "Scene", "SceneError", "generate_scene"]
