# The physics start (benchmarks/README.md, "The physics start"): imunet-residual starts as the
# bias-calibrated gyroscope integration (gyro-calibrated) and must not make it worse; over five
# seeds, beside gyro-calibrated and constant velocity, on the synthetic dataset (EuRoC-size IMU
# biases), rpr, the quick preset at a third of its samples per epoch (400), and the choice of the
# correction's learning rate (physics-start-choice.yaml, two seeds, validation only).
#   vibench bench experiments/physics-start.yaml --dry-run
#   vibench bench experiments/physics-start.yaml --out runs/bench/physics-start
#   vibench table runs/bench/physics-start --metric rel --stat median --baseline gyro-calibrated --ci 95 --decimals 5
name: physics-start
include:
  - physics-start-choice.yaml
preset: quick
seeds: 5
tasks: [rpr]
datasets:
  synthetic: [default]
set: {samples_per_epoch: 400}
methods:
  imunet-residual: {}
  gyro-calibrated: {}
  constant-velocity: {}
