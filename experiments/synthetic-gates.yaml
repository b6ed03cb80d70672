# The synthetic counterpart of the paper's gate analysis: MMTM apr and rpr fusion (the runs of the
# other parts, one run each) predicted under the paper's image corruptions with the gates
# recorded. Part of experiments/synthetic-paper.yaml.
#   vibench report runs/bench/synthetic-paper --paper
name: synthetic-gates
preset: quick
seeds: 2
datasets:
  synthetic: [default]
corruptions: [salt_pepper:3, blur:3, occlusion:5, patch:3, other_image:5, noise_blur:3]
record_gates: true
methods:
  posenet: {}
  flownet: {}
  imunet: {tasks: [rpr]}
  mmtm: {}
