# AuxiLearn with the paper's two auxiliary networks, non-linear (the default, also in
# paper-tables.yaml: planned once) and convolutional, rows of table_results1-3; they start from
# the PoseNet and IMUNet runs of the same seed. Part of experiments/paper.yaml.
name: paper-auxilearn
preset: paper
seeds: 3
tasks: [apr]
datasets:
  euroc: [default]
  penncosyvio: all
  industryvi: all
methods:
  posenet: {}
  imunet: {tasks: [rpr]}
  auxilearn:
    variants:
      nonlinear: {}
      conv: {set: {auxnet: conv}}
device: auto
