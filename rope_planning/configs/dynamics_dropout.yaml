kind: dynamics
variant: dropout
residual: true
hidden: [256, 256]
dropout: 0.1
ensemble_size: 8       # MC-dropout samples at prediction time
train:
  horizon: 5
