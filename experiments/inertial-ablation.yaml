# Why IMUNet does not beat integrating the gyroscope: its training budget against what it is
# asked to learn. IMUNet with the quick preset (6 epochs), four times the epochs, and a window of
# 50 IMU samples (0.25 s around the interval) instead of the paper's 200 (1 s, of which the
# 50 ms interval is a twentieth); the gyroscope references beside them. Synthetic dataset
# (EuRoC-size IMU biases), rpr, five seeds; validation decides, the test columns are reported.
#   vibench bench experiments/inertial-ablation.yaml --out runs/bench/inertial-ablation
#   vibench table runs/bench/inertial-ablation --metric rel --stat median --baseline gyro-integration --ci 95
name: inertial-ablation
preset: quick
seeds: 5
tasks: [rpr]
datasets:
  synthetic: [default]
methods:
  imunet:
    variants:
      quick: {}
      epochs-x4: {set: {epochs: 24}}
      window-50: {set: {window: 50}}
      window-50-epochs-x4: {set: {window: 50, epochs: 24}}
  gyro-integration: {}
  gyro-calibrated: {}
