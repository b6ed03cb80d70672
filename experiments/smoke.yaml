# Smoke test of the whole bench: the trivial references and tiny budgets of the baselines and one
# fusion method (one epoch of 32 samples at 32x32), two seeds. Each run takes seconds (the
# fusion run about a minute on the full synthetic dataset: it predicts both test sequences).
#   vibench bench experiments/smoke.yaml --out runs/bench/smoke
#   vibench table runs/bench/smoke --only task=apr --metric med --stat median --baseline mean-pose
# The numbers say nothing about the methods: the learned runs barely train.
name: smoke
preset: quick
seeds: [0, 1]
datasets:
  synthetic: [default]
set: {image_size: 32, eval_batch_size: 64}
methods:
  mean-pose: {}
  zero-motion: {}
  constant-velocity: {}
  gyro-integration: {}
  posenet:
    set: {epochs: 1, samples_per_epoch: 32, batch_size: 16}
  imunet:
    set: {epochs: 1, samples_per_epoch: 32, batch_size: 16}
  concat:
    tasks: [apr]
    set: {epochs: 1, samples_per_epoch: 32, batch_size: 16}
