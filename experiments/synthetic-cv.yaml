# The synthetic counterpart of table_results6: the rpr methods of the paper's ATE table trained on
# the default split and on default-swapped (train and test exchanged), so that each of the six
# sequences is tested once by a model that never saw it; quick preset, five seeds (the fusion
# methods start from the FlowNet and IMUNet runs of the same split and seed), with the constant
# velocity reference. Part of experiments/synthetic-paper.yaml.
#   vibench table runs/bench/synthetic-paper --only task=rpr,corruption=-,variant=- --metric ate --baseline constant-velocity --ci 95
name: synthetic-cv
preset: quick
seeds: 5
tasks: [rpr]
datasets:
  synthetic: [default, default-swapped]
methods:
  constant-velocity: {}
  imunet: {}
  flownet: {}
  concat: {}
  concat-bilstm: {}
  ssf: {}
  ssf-bilstm: {}
  mmtm: {}
