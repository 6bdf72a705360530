# Probabilistic ensemble (PETS): 4 Gaussian members, learned soft log-variance bounds, per-coordinate
# variance scale fitted on the validation split. See docs/models.md, "Dynamics".
kind: dynamics
variant: pe
residual: true
hidden: [256, 256]
ensemble_size: 4
nll_steps: 0           # Gaussian NLL on every rollout step
mse_weight: 0.0
calibrate: true
train:
  horizon: 5
  lr: 0.001
  batch_size: 64
  max_epochs: 200
  patience: 10
  val_fraction: 0.15
  weight_decay: 0.0
  seed: 0
