"""How the models are made: training, labels, evaluation, metrics and statistics, run directories.

Imports `rope_planning.models` (the networks and checkpoints the planner loads); nothing in models or
planning imports this package. The modules import torch where they need it; this file imports nothing.
"""
