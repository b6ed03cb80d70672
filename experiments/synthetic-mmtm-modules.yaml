# The synthetic counterpart of table_results_mmtm_modules: MMTM apr fusion with each of the seven
# module placements, fine-tuned from the PoseNet and IMUNet runs of the same seed (quick preset,
# five seeds). Part of experiments/synthetic-paper.yaml.
#   vibench table runs/bench/synthetic-paper --only task=apr,corruption=- --only variant=-,F--,-F-,--F,FF-,F-F,-FF,FFF \
#     --metric med --stat median --baseline posenet --ci 95
name: synthetic-mmtm-modules
preset: quick
seeds: 5
tasks: [apr]
datasets:
  synthetic: [default]
methods:
  posenet: {}
  imunet: {tasks: [rpr]}
  mmtm:
    variants:
      F--: {set: {modules: F--}}
      -F-: {set: {modules: -F-}}
      --F: {set: {modules: --F}}
      FF-: {set: {modules: FF-}}
      F-F: {set: {modules: F-F}}
      -FF: {set: {modules: -FF}}
      FFF: {set: {modules: FFF}}
