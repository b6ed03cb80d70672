# The synthetic counterpart of the paper's gate analysis: MMTM apr and rpr fusion predicted under
# the paper's image corruptions with the gates recorded. The MMTM runs are trained for 10 epochs,
# not the quick preset's 3: after 3 epochs the third module's gates are still close to where they
# started (mean |sigmoid - 0.5| 0.06 visual, 0.10 inertial, from 0.024 at the start), after 10
# they have left it (0.13, 0.28) -- benchmarks/bench_mmtm_init.py, a small synthetic set, 3 seeds
# -- so that the counts above 0.5 say what the module learned, not the sign of small drifts.
# Part of experiments/synthetic-paper.yaml.
#   vibench report runs/bench/synthetic-paper --paper
name: synthetic-gates
preset: quick
seeds: 5
datasets:
  synthetic: [default]
corruptions: [salt_pepper:3, blur:3, occlusion:5, patch:3, other_image:5, noise_blur:3]
record_gates: true
methods:
  posenet: {}
  flownet: {}
  imunet: {tasks: [rpr]}
  mmtm:                      # runs of their own (mmtm@gates), not the other parts' 3-epoch ones
    variants:
      gates: {set: {epochs: 10}}
