"""rope_planning: plan rope manipulation in clutter with learned dynamics, and know where not to trust them."""

from rope_planning.version import __version__

__all__ = ["__version__"]
