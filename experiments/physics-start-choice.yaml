# The choice of imunet-residual's correction_lr_mult on validation (the default, 0.01, is the
# runs of physics-start.yaml): 1 (the correction at the full learning rate) and 0.1, seeds 0-1,
# the same budget. Part of experiments/physics-start.yaml.
name: physics-start-choice
preset: quick
seeds: 2
tasks: [rpr]
datasets:
  synthetic: [default]
set: {samples_per_epoch: 400}
methods:
  imunet-residual:
    variants:
      lr-mult-1: {set: {correction_lr_mult: 1}}
      lr-mult-0.1: {set: {correction_lr_mult: 0.1}}
