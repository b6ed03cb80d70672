# The fusion methods' inertial branch on the physics (`--set gyro_residual=true`, not the paper's
# networks): concatenation fusion (RPR_V-RPR_I) with the paper's inertial branch, fine-tuned from
# FlowNet and IMUNet, against the same network whose Δq is the integrated gyroscope corrected
# (fine-tuned from FlowNet and imunet-residual); the single-modality branches and the physics
# references beside them. Synthetic dataset, rpr, quick preset, five seeds.
#   vibench bench experiments/inertial-fusion.yaml --out runs/bench/inertial-fusion
#   vibench table runs/bench/inertial-fusion --metric rel --stat median --baseline imunet --ci 95
#   vibench table runs/bench/inertial-fusion --metric rel --stat median --baseline imunet-residual --ci 95
#   vibench table runs/bench/inertial-fusion --metric ate --baseline constant-velocity --ci 95
name: inertial-fusion
preset: quick
seeds: 5
tasks: [rpr]
datasets:
  synthetic: [default]
methods:
  flownet: {}
  imunet: {}
  imunet-residual: {}
  gyro-calibrated: {}
  constant-velocity: {}
  concat:
    variants:
      paper-branch: {}
      gyro: {set: {gyro_residual: true}, start_from: {visual: flownet, imu: imunet-residual}}
