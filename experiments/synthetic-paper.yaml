# The synthetic counterparts of the paper's experiments that its tables 1-4 do not hold: the
# seven MMTM placements (apr), the cross-validated ATE of every sequence (rpr), and the gate
# analysis under image corruptions; the `quick` preset on the synthetic dataset, sized for a
# 2-core machine. Each part is a file of its own.
#   vibench bench experiments/synthetic-paper.yaml --dry-run
#   vibench bench experiments/synthetic-paper.yaml --out runs/bench/synthetic-paper
name: synthetic-paper
include:
  - synthetic-mmtm-modules.yaml
  - synthetic-cv.yaml
  - synthetic-gates.yaml
