# The inertial branch against the physics: IMUNet, the physics-residual IMUNet, the two gyroscope
# integration references (raw, and with the bias fitted on the training split) and constant
# velocity, on the synthetic dataset (EuRoC-size IMU biases), the `quick` preset, five seeds.
#   vibench bench experiments/inertial.yaml --out runs/bench/inertial
#   vibench table runs/bench/inertial --metric rel --stat median --baseline gyro-integration --ci 95
#   vibench table runs/bench/inertial --metric rel --stat median --baseline gyro-calibrated --ci 95
#   vibench table runs/bench/inertial --metric ate --baseline constant-velocity --ci 95
name: inertial
preset: quick
seeds: 5
datasets:
  synthetic: [default]
methods:
  imunet: {}
  imunet-residual: {}
  gyro-integration: {}
  gyro-calibrated: {}
  constant-velocity: {}
