# The paper's grid: every method for each task it supports on EuRoC, PennCOSYVIO (fast, slow)
# and IndustryVI (its four train/test pairs), with the paper's training set-up (`paper`
# preset: 1000 epochs, batch 50, 224x224; GPU-sized: use --device cuda, or --executor ray on a
# cluster). The datasets must be on disk (see README, "Datasets").
#   vibench bench experiments/paper.yaml --dry-run
#   vibench bench experiments/paper.yaml --executor ray --address auto --device cuda --out /shared/runs/paper
name: paper
preset: paper
seeds: 3
datasets:
  euroc: all
  penncosyvio: all
  industryvi: all
methods: all
device: auto
