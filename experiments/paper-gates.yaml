# The paper's gate analysis (its figure of sigmoid activations above 0.5): MMTM fusion for apr
# and rpr on EuRoC, predicted on clean test images and under the paper's image corruptions with
# the fusion gates recorded; `vibench report DIR --paper` counts the third module's gates above
# 0.5 for the visual and the inertial branch. The MMTM runs are those of the other parts (one
# run each); only the corrupted predictions are added. Part of experiments/paper.yaml.
name: paper-gates
preset: paper
seeds: 3
datasets:
  euroc: [default]
corruptions: [salt_pepper:3, blur:3, occlusion:5, patch:3, other_image:5, noise_blur:3, blur:3+patch:3, blur:3+occlusion:5]
record_gates: true
methods:
  posenet: {}
  flownet: {}
  imunet: {tasks: [rpr]}
  mmtm: {}
device: auto
