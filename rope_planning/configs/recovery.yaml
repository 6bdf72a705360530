# Recovery network: predicts the fraction of 32 sampled actions the classifier accepts after this action.
kind: recovery
hidden: [128, 128]
n_samples: 32          # actions sampled per state to label "stuck" and the recovery probability
positive_weight: null  # null = n_negative / n_positive
stuck_threshold: 0.0    # recovery probability at or below which a state is stuck (reference: 0)
max_trajectories: 800  # label only the first N trajectories (about 5-12 ms per state on one core); 0 = all.
                       # 200 gave too few stuck states once the classifier was calibrated (3.5 % of dragging
                       # states): one seed of three collapsed (0.81x random); 800: 1.92-1.94x at all three
extra_actions: 8       # per stuck state, 8 more simulated random valid actions as examples (escape rate
                       # of the network's choice, dual: 0.30 -> 0.45; dragging 0.74 -> 0.87)
train:
  lr: 0.001
  batch_size: 64
  max_epochs: 60
  patience: 8
  val_fraction: 0.2
  seed: 0
