# Table 1's IMUNet row (table_results1): IMUNet trained on the apr setting's sequences (MH_01,
# MH_03, MH_05; tested on MH_02, MH_04), the rpr split `machine-hall` -- not Table 4's IMUNet,
# which trains on the machine hall and the Vicon rooms. The paper's training set-up, three seeds.
# Part of experiments/paper.yaml.
name: paper-imunet-apr
preset: paper
seeds: 3
datasets:
  euroc: [machine-hall]
methods:
  imunet: {tasks: [rpr]}
device: auto
