kind: dynamics
variant: gaussian
residual: true
hidden: [256, 256]
train:
  horizon: 1           # NLL on one-step predictions
