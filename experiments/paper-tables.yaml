# The paper's tables 1-4 (table_results1-4): every registered method (third-party plugins too,
# when installed) for each task it supports, on EuRoC (its default splits), PennCOSYVIO (fast,
# slow) and IndustryVI (its four train/test pairs); the paper's training set-up, three seeds.
# Part of experiments/paper.yaml.
name: paper-tables
preset: paper
seeds: 3
datasets:
  euroc: [default]
  penncosyvio: all
  industryvi: all
methods: all
device: auto
