# Reliability classifier with the cheap environment encoding: signed distance of the obstacles at
# the current and predicted rope points and grippers, fed with the states and action to an MLP.
kind: classifier
encoder: sdf           # sdf | grid
hidden: [128, 128]
threshold: null        # label threshold on ||true - predicted|| of the rope vector (m); null = task default
start_threshold: null  # drop windows whose start already disagrees by more than this; null = threshold
use_disagreement: true  # log10 of the ensemble disagreement as input (AUROC dual 0.64 -> 0.71, dragging 0.83 -> 0.84)
sdf_gradient: false     # the gradient features made the MLP overfit (dragging AUROC 0.80 with, 0.83 without)
label_horizon: 3       # open-loop steps per labelling window; the start of each must agree
max_examples: 0        # 0 = all
downsample: false      # balance by class weights on all data (down-sampling to equal counts measured worse)
dropout: 0.0
calibrate: true        # Platt scaling on the validation trajectories, folded into the last layer (ECE 0.14 -> 0.02)
# Levers measured on held-out data at 1500 cluttered trajectories (docs/models.md, "Levers"):
members: 5             # mean logit of 5 MLPs: dragging AUROC +0.007 [+0.004, +0.010] over 1, dual +0.000; +0.03 ms
contact_features: false  # distance change, segment minimum, near flags, penetration: -0.002 / -0.003, +0.06 ms
contact_margin: 0.03
error_weight: 0.0      # auxiliary log-error output at 0.5: +0.005 [-0.000, +0.010] / +0.002 [-0.007, +0.010]
train:
  lr: 0.001
  batch_size: 64
  max_epochs: 60
  patience: 8
  val_fraction: 0.2
  seed: 0
