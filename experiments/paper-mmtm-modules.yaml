# table_results_mmtm_modules: MMTM fusion (apr, EuRoC) with the seven placements of its modules
# at the three insertion points ("F": a module, "-": none), each started from the PoseNet and
# IMUNet runs of the same seed. Scored as the paper's table: e_med,p, e_ATE, e_ATLE, e_med,q of the
# absolute trajectory and of the relative head's chained poses. Part of experiments/paper.yaml.
name: paper-mmtm-modules
preset: paper
seeds: 3
tasks: [apr]
datasets:
  euroc: [default]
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
device: auto
