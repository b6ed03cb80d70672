# The paper, every table and figure: its experiments on EuRoC, PennCOSYVIO (fast, slow) and
# IndustryVI (its four train/test pairs), with the paper's training set-up (`paper` preset: 1000
# epochs, batch 50, 224x224; GPU-sized: use --device cuda, or --executor ray on a cluster). Each
# part is an experiment file of its own; a run two parts share is one run. The datasets must be on
# disk (see README, "Datasets").
#   vibench bench experiments/paper.yaml --dry-run
#   vibench bench experiments/paper.yaml --executor ray --address auto --device cuda --out /shared/runs/paper
#   vibench report /shared/runs/paper --paper         # every table of the paper, published values beside
name: paper
include:
  - paper-tables.yaml          # table_results1-4: every method, every dataset
  - paper-auxilearn.yaml       # AuxiLearn's convolutional variant, a row of tables 1-3
  - paper-mmtm-modules.yaml    # table_results_mmtm_modules: the seven MMTM placements (apr, EuRoC)
  - paper-euroc-cv.yaml        # table_results6: the EuRoC ATE of all 11 sequences, cross-validated
  - paper-imunet-apr.yaml      # table_results1's IMUNet row: the apr setting's sequences (machine-hall)
  - paper-gates.yaml           # the gate analysis figure: MMTM gates under image corruptions
