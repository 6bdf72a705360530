# Reference-style classifier: local occupancy grid around the predicted rope (obstacles, current
# rope, predicted rope as three channels) through a small 3-D CNN, plus the states and action.
kind: classifier
encoder: grid
hidden: [128]
grid_shape: null       # cells; null = task default: [24, 24, 4] planar (dragging), [16, 16, 16] 3-D (dual)
grid_resolution: null  # m per cell; null = task default: 0.03 planar, 0.05 3-D
conv_channels: [8, 16]
use_disagreement: true
label_horizon: 3
max_examples: 20000    # voxel inputs are large; cap the training set
downsample: true       # the reference's balancing (equal class counts)
train:
  lr: 0.001
  batch_size: 64
  max_epochs: 40
  patience: 6
  val_fraction: 0.2
  seed: 0
