# table_results6: the EuRoC ATE of every sequence. The paper's rows are "cross-validated and
# evaluated on all testing sequences" without a protocol; vibench reads it as two folds: the
# default rpr split and default-swapped (train and test exchanged), so every sequence is tested
# once by a model that never saw it (5-6 training sequences per fold, as in the paper's split).
# The leave-one-out reading is generated too (splits loo-MH_01 ... loo-V2_03: use
# `euroc: ["loo-*"]`). The paper's rows: IMUNet, FlowNet and the RPR_V-RPR_I fusion methods.
# Part of experiments/paper.yaml.
name: paper-euroc-cv
preset: paper
seeds: 3
tasks: [rpr]
datasets:
  euroc: [default, default-swapped]
methods:
  imunet: {}
  flownet: {}
  concat: {}
  concat-bilstm: {}
  ssf: {}
  ssf-bilstm: {}
  mmtm: {}
device: auto
