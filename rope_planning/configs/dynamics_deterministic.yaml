kind: dynamics
variant: deterministic
residual: true
hidden: [256, 256]
train:
  horizon: 5
