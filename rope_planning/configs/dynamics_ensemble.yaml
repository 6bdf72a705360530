# The deterministic ensemble of 4 (rollout MSE; the default before the probabilistic ensemble). See docs/models.md.
kind: dynamics
variant: ensemble      # deterministic | gaussian | ensemble | dropout
residual: true
hidden: [256, 256]
ensemble_size: 4
dropout: 0.0
env_features: false
train:
  horizon: 5           # rollout loss over this many steps
  lr: 0.001
  batch_size: 64
  max_epochs: 200
  patience: 10
  val_fraction: 0.15
  weight_decay: 0.0
  seed: 0
