"""Moved to `rope_planning.tasks.feasibility`; this alias goes once its last importers are updated."""

from rope_planning.tasks.feasibility import action_valid, sample_valid_action, sample_valid_actions

__all__ = ["action_valid", "sample_valid_action", "sample_valid_actions"]
