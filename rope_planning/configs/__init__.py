"""Named YAML presets of the learned models (see rope_planning.models.config)."""
