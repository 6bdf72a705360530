# Residual dynamics, probabilistic ensemble of 4 (the planner's default model; PETS-style Gaussian
# members, calibrated variance). The deterministic ensemble is `dynamics_ensemble`. See docs/models.md.
kind: dynamics
variant: pe            # deterministic | gaussian | ensemble | dropout | pe
residual: true
hidden: [256, 256]
ensemble_size: 4
dropout: 0.0
env_features: false
nll_steps: 1           # pe: Gaussian NLL of the first rollout step ...
nll_detach_mean: true  # ... training the log-variance head only
mse_weight: 4.0        # pe: the means learn from the rollout MSE (keeps the 10-step error)
calibrate: true        # pe: per-coordinate variance scale fitted on the validation split
train:
  horizon: 5           # rollout loss over this many steps
  lr: 0.001
  batch_size: 64
  max_epochs: 200
  patience: 10
  val_fraction: 0.15
  weight_decay: 0.0
  seed: 0
