# Planner preset "quick": a seeded, clock-free trial in seconds, for smoke runs and byte-for-byte comparisons.
# The extensions budget (planning/trial_clock.py): an attempt stops after 2,000 tree extensions, a trial after
# 6,000, so a seed gives the same record on any machine; everything else at the defaults.
trial:
  budget_kind: extensions
  attempt_extensions: 2000
  trial_extensions: 6000
