# The reproduction: every registered method (third-party plugins too, when installed) for each
# task it supports on the synthetic dataset, with the `quick` preset, over five seeds. Fusion
# methods start from the baselines of the same seed (PoseNet for apr, FlowNet for rpr, IMUNet for
# the IMU branch), as the paper's start from pretrained single-modality networks.
#   vibench bench experiments/synthetic.yaml --dry-run        # the plan and a time estimate
#   vibench bench experiments/synthetic.yaml --jobs 2         # 5 seeds of every method: about 3.0 h on 2 cores (--dry-run)
#   vibench table runs/bench/synthetic --only task=apr --metric med --stat median --baseline posenet --ci 95
name: synthetic
preset: quick
seeds: 5
datasets:
  synthetic: [default]
methods: all
