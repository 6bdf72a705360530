# The "full dynamics" baseline: residual MLP that also sees the signed distance of the obstacles
# at the rope points and grippers; trained on constrained (cluttered) data.
kind: dynamics
variant: deterministic
residual: true
hidden: [256, 256]
env_features: true
train:
  horizon: 5            # features are recomputed at the predicted states; horizon 1 diverged open loop
