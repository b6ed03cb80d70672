# The whole path at the paper's size (#37): the `paper` preset (224x224, batch 50, the paper's
# networks) on the EuRoC-sized synthetic workload, a few steps per method instead of 1000 epochs:
# image caches, PoseNet, FlowNet, IMUNet, MMTM apr and rpr (from those baselines, as the paper
# starts), one PGO method, validation, prediction of a whole test sequence (MH_04, 2,030 frames),
# eval and the table. It checks that nothing breaks or runs out of memory at this size and gives
# each stage's cost on this machine; the numbers say nothing about the methods (they barely train).
#   vibench data synth synthetic-euroc                       # once, about 30 min (3.6 GB)
#   vibench bench experiments/scale.yaml --dry-run
#   vibench bench experiments/scale.yaml --out runs/bench/scale
#   vibench table runs/bench/scale --metric ate
# benchmarks/README.md ("experiments/scale.yaml") has what it measured.
name: scale
preset: paper
seeds: [0]
datasets:
  synthetic-euroc: [short]
set: {epochs: 1, max_batches: 10}
methods:
  posenet: {}
  flownet: {}
  imunet: {}
  mmtm:
    tasks: [apr, rpr]
  apr-rpr-pgo: {}
