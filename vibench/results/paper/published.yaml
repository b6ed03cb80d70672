# The paper's published results, transcribed from its LaTeX source (../shared/paper/benchmark-paper.tex,
# the tables named by `label`) -- reference values, not computed by vibench. Each table lists its
# columns (sequence, vibench metric and quantity, unit, the paper's header) and its rows (the
# paper's row label, the vibench method and options that reproduce it, or `literature: true` for
# the other works the paper quotes); a row's `values` are the paper's numbers in column order,
# null where it prints '-' or nothing. tests/test_published.py parses the .tex and checks every
# number here against it. Units: m and deg; relative errors per frame interval (Δm, Δdeg).
# A row's `split` is its own where it differs from its columns'; `reproducible: false` with a
# `reason` marks a row or column the paper does not describe well enough to make its runs; a
# row's `notes` keep what the paper itself prints inconsistently; a table's `splits` are the
# splits (patterns) that may fill its columns that name none. Every row was checked once for
# which runs it is (the paper's text on each table's training sequences), and the tables of
# `vibench table --paper` show all of these in their captions.
paper: "Benchmarking Visual-Inertial Deep Multimodal Fusion for Relative Pose Regression and Odometry-aided Absolute Pose Regression"
source: ../shared/paper/benchmark-paper.tex
tables:
  - label: table_results1
    title: "APR_V-RPR_I fusion on EuRoC MAV: median absolute and relative errors"
    dataset: euroc
    task: apr
    split: default
    columns:
      - {sequence: MH_02, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {sequence: MH_02, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {sequence: MH_02, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {sequence: MH_02, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {sequence: MH_04, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {sequence: MH_04, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {sequence: MH_04, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {sequence: MH_04, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
    rows:
      - {label: "APR_V: PoseNet", method: posenet, values: [0.9249, 3.1718, null, null, 0.9405, 3.1086, null, null]}
      - {label: "RPR_I: IMUNet", method: imunet, task: rpr, split: machine-hall, values: [null, null, 0.0276, 0.0741, null, null, 0.031, 0.1073],
         notes: "the apr setting's IMUNet, trained on the machine hall's MH_01, MH_03, MH_05 as this table's other rows (hence not table_results4's IMUNet, trained on the machine hall and the Vicon rooms: 0.0222 against 0.0276 m on MH_02); vibench's rpr split machine-hall"}
      - {label: "MapNet", method: mapnet, values: [0.9859, 3.1879, null, null, 0.9905, 3.1898, null, null]}
      - {label: "MapNet+PGO", method: mapnet-pgo, values: [0.9435, 3.1656, null, null, 0.969, 3.1156, null, null]}
      - {label: "APR_V-RPR_I+PGO", method: apr-rpr-pgo, values: [0.6914, 3.105, 0.035, 0.4124, 0.7211, 3.1532, 0.0352, 0.4111],
         notes: "the text fuses with soft fusion, the appendix's parameter count (7,304,238) is concatenation + BiLSTM's; vibench follows the count"}
      - {label: "Late Fusion (concat)", method: concat, values: [0.9079, 3.1232, 0.0381, 0.6801, 0.9777, 3.1134, 0.0483, 0.5832]}
      - {label: "Late Fusion (concat) + BiLSTM", method: concat-bilstm, values: [0.7902, 3.1452, 0.0299, 0.5062, 0.8391, 3.1164, 0.0471, 0.5604]}
      - {label: "Late Fusion (SSF)", method: ssf, values: [0.9739, 3.1744, 0.0567, 0.685, 0.9254, 3.1164, 0.0453, 0.9805]}
      - {label: "Late Fusion (SSF) + BiLSTM", method: ssf-bilstm, values: [0.8114, 3.1538, 0.0296, 0.567, 0.7862, 3.1277, 0.024, 0.569]}
      - {label: "MMTM (3 modules)", method: mmtm, options: {modules: FFF}, values: [0.8356, 3.1782, 0.0194, 0.0601, 1.1218, 3.1207, 0.0202, 0.08],
         notes: "the same model as the (F F F) row of table_results_mmtm_modules, but three cells differ there: MH_02 e_med,q 3.1782 against 3.1812, MH_04 e_med,p 1.1218 against 1.0997, MH_04 e_med,q 3.1207 against 3.1607"}
      - {label: "AuxiLearn (non-linear)", method: auxilearn, options: {auxnet: nonlinear}, values: [0.8612, 3.0266, 0.0371, 0.5671, 0.7979, 3.0996, 0.0631, 0.5851]}
      - {label: "AuxiLearn (convolutional)", method: auxilearn, options: {auxnet: conv}, values: [0.905, 3.1984, 0.0371, 0.5561, 0.8711, 3.1047, 0.0612, 0.5873]}
      - {label: "BNN + Late Fusion", method: bnn, values: [0.7925, 3.1878, null, null, 0.8523, 3.0285, null, null]}
  - label: table_results2
    title: "APR_V-RPR_I fusion on PennCOSYVIO: median absolute and relative errors"
    dataset: penncosyvio
    task: apr
    columns:
      - {split: fast, sequence: bf, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {split: fast, sequence: bf, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {split: fast, sequence: bf, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {split: fast, sequence: bf, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {split: slow, sequence: bs, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {split: slow, sequence: bs, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {split: slow, sequence: bs, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {split: slow, sequence: bs, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
    rows:
      - {label: "APR_V: PoseNet", method: posenet, values: [1.821, 3.1129, null, null, 1.4125, 3.1411, null, null]}
      - {label: "RPR_I: IMUNet", method: imunet, task: rpr, values: [null, null, 0.1091, 1.0573, null, null, 0.0393, 0.5714],
         notes: "the same numbers as table_results4's PennCOSYVIO IMUNet (rounded there): one run per split serves both"}
      - {label: "MapNet", method: mapnet, values: [3.3017, 3.1146, null, null, 3.2557, 3.1317, null, null]}
      - {label: "MapNet+PGO", method: mapnet-pgo, values: [3.413, 3.1211, null, null, 3.8911, 3.1412, null, null]}
      - {label: "APR_V-RPR_I+PGO", method: apr-rpr-pgo, values: [2.5563, 3.1016, 0.0402, 0.7134, 2.3142, 3.136, 0.02, 0.7099]}
      - {label: "Late Fusion (concat)", method: concat, values: [2.2365, 3.1028, 0.0385, 0.8305, 2.0696, 3.139, 0.1013, 0.9348]}
      - {label: "Late Fusion (concat) + BiLSTM", method: concat-bilstm, values: [1.6543, 3.0962, 0.0281, 0.8162, 1.7389, 3.1309, 0.0974, 1.0773]}
      - {label: "Late Fusion (SSF)", method: ssf, values: [1.8693, 3.1021, 0.0321, 0.8213, 1.6552, 3.1356, 0.0863, 0.8762]}
      - {label: "Late Fusion (SSF) + BiLSTM", method: ssf-bilstm, values: [1.1249, 3.1037, 0.018, 0.7571, 1.2341, 3.1287, 0.0291, 0.8123]}
      - {label: "MMTM (3 modules)", method: mmtm, options: {modules: FFF}, values: [1.0557, 3.1378, 0.0328, 0.6695, 1.198, 3.1008, 0.0976, 0.9073]}
      - {label: "AuxiLearn (non-linear)", method: auxilearn, options: {auxnet: nonlinear}, values: [1.5402, 3.0944, 0.041, 1.0195, 1.3008, 3.1397, 0.0525, 1.0881]}
      - {label: "AuxiLearn (convolutional)", method: auxilearn, options: {auxnet: conv}, values: [1.8931, 3.1098, 0.0451, 1.022, 1.8964, 3.1401, 0.1006, 1.102]}
      - {label: "BNN + Late Fusion", method: bnn, values: [2.111, 3.1136, null, null, 1.6569, 3.145, null, null]}
  - label: table_results3
    title: "APR_V-RPR_I fusion on IndustryVI: median absolute and relative errors"
    dataset: industryvi
    task: apr
    notes: "each column group is one train/test pair (split); the sequence is its test sequence"
    columns:
      - {split: train1-test1, sequence: test1, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {split: train1-test1, sequence: test1, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {split: train1-test1, sequence: test1, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {split: train1-test1, sequence: test1, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {split: train1-test2, sequence: test2, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {split: train1-test2, sequence: test2, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {split: train1-test2, sequence: test2, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {split: train1-test2, sequence: test2, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {split: train2-test1, sequence: test1, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {split: train2-test1, sequence: test1, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {split: train2-test1, sequence: test1, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {split: train2-test1, sequence: test1, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {split: train2-test2, sequence: test2, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {split: train2-test2, sequence: test2, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {split: train2-test2, sequence: test2, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {split: train2-test2, sequence: test2, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
    rows:
      - {label: "APR_V: PoseNet", method: posenet, values: [1.8231, 9.6742, null, null, 1.6429, 7.8564, null, null, 1.9345, 6.2314, null, null, 1.6438, 7.3452, null, null]}
      - {label: "RPR_I: IMUNet", method: imunet, task: rpr, values: [null, null, 0.03, 0.8867, null, null, 0.0295, 0.7743, null, null, 0.0278, 0.6134, null, null, 0.0265, 0.9641],
         notes: "none of its four train/test pairs gives table_results4's IndustryVI IMUNet numbers (Test 1: 0.0295 m / 0.81 deg, Test 2: 0.029 / 0.861)"}
      - {label: "MapNet", method: mapnet, values: [1.9012, 10.12, null, null, 1.899, 8.1803, null, null, 1.9019, 6.9678, null, null, 1.6891, 8.4012, null, null]}
      - {label: "MapNet+PGO", method: mapnet-pgo, values: [1.8865, 9.9905, null, null, 1.8126, 7.9078, null, null, 1.8991, 6.912, null, null, 1.6694, 8.1021, null, null]}
      - {label: "APR_V-RPR_I+PGO", method: apr-rpr-pgo, values: [1.8681, 9.8901, 0.0481, 0.9841, 1.7106, 7.1193, 0.0458, 0.7925, 1.8379, 6.2731, 0.0419, 0.9251, 1.6234, 7.8351, 0.0413, 0.9811]}
      - {label: "Late Fusion (concat)", method: concat, values: [1.8945, 9.8976, 0.0342, 0.9995, 1.9016, 8.2087, 0.0335, 0.8121, 1.8154, 7.721, 0.04, 1.1301, 1.5342, 8.691, 0.2107, 1.2004]}
      - {label: "Late Fusion (concat) + BiLSTM", method: concat-bilstm, values: [1.6014, 5.1032, 0.0301, 0.9012, 1.6521, 5.8724, 0.0271, 0.861, 1.6231, 6.0013, 0.0242, 0.9221, 1.3092, 6.0123, 0.0254, 0.7449]}
      - {label: "Late Fusion (SSF)", method: ssf, values: [1.7613, 9.5848, 0.0315, 0.9491, 1.8616, 7.1069, 0.0321, 0.7867, 1.7823, 7.321, 0.0381, 1.2031, 1.5005, 8.2451, 0.1097, 1.3164]}
      - {label: "Late Fusion (SSF) + BiLSTM", method: ssf-bilstm, values: [1.5875, 5.2016, 0.0214, 0.9823, 1.5216, 5.763, 0.026, 0.7967, 1.6823, 5.4601, 0.0278, 0.9231, 1.3215, 5.0291, 0.0257, 0.9164]}
      - {label: "MMTM (3 modules)", method: mmtm, options: {modules: FFF}, values: [1.655, 5.2045, 0.0374, 0.8179, 1.5775, 5.8832, 0.0443, 1.0797, 1.7836, 5.6034, 0.0378, 0.9709, 1.484, 5.2451, 0.0401, 0.8726]}
      - {label: "AuxiLearn (non-linear)", method: auxilearn, options: {auxnet: nonlinear}, values: [1.6845, 6.2312, 0.031, 0.9931, 1.614, 5.8834, 0.0312, 0.8127, 1.6941, 5.8848, 0.0305, 1.0867, 1.3341, 5.0221, 0.0213, 0.8934]}
      - {label: "AuxiLearn (convol.)", method: auxilearn, options: {auxnet: conv}, values: [1.818, 9.7841, 0.0332, 0.9836, 1.9011, 8.3024, 0.0367, 0.8651, 1.7983, 6.9812, 0.0361, 1.1331, 1.567, 7.8938, 0.2207, 1.1956]}
      - {label: "BNN + Late Fusion", method: bnn, values: [1.7956, 9.7547, null, null, 1.7691, 8.1268, null, null, 1.8251, 7.3289, null, null, 1.5476, 7.8751, null, null]}
  - label: table_results_mmtm_modules
    title: "MMTM module placements, APR_V-RPR_I on EuRoC MAV"
    dataset: euroc
    task: apr
    split: default
    notes: "the columns under the relative pose group (predictions: relative) score the trajectory chained from the relative head's predictions"
    columns:
      - {sequence: MH_02, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {sequence: MH_02, metric: ate, quantity: translation, unit: m, header: "e_ATE"}
      - {sequence: MH_02, metric: atle, quantity: translation, unit: m, header: "e_ATLE"}
      - {sequence: MH_02, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {sequence: MH_02, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {sequence: MH_02, metric: ate, quantity: translation, unit: m, header: "e_ATE", predictions: relative}
      - {sequence: MH_02, metric: atle, quantity: translation, unit: m, header: "e_ATLE", predictions: relative}
      - {sequence: MH_02, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {sequence: MH_04, metric: med, quantity: position, unit: m, header: "e_med,p"}
      - {sequence: MH_04, metric: ate, quantity: translation, unit: m, header: "e_ATE"}
      - {sequence: MH_04, metric: atle, quantity: translation, unit: m, header: "e_ATLE"}
      - {sequence: MH_04, metric: med, quantity: orientation, unit: deg, header: "e_med,q"}
      - {sequence: MH_04, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {sequence: MH_04, metric: ate, quantity: translation, unit: m, header: "e_ATE", predictions: relative}
      - {sequence: MH_04, metric: atle, quantity: translation, unit: m, header: "e_ATLE", predictions: relative}
      - {sequence: MH_04, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
    rows:
      - {label: "(F - -)", method: mmtm, options: {modules: F--}, values: [0.8399, 3.2603, 0.3111, 3.198, 0.0205, 1.7572, 0.0691, 0.0661, 1.1084, 3.9618, 0.4497, 3.1156, 0.0249, 3.7785, 0.0661, 0.0818]}
      - {label: "(- F -)", method: mmtm, options: {modules: -F-}, values: [0.9512, 3.2789, 0.3114, 3.194, 0.0219, 2.0637, 0.0705, 0.0645, 1.1098, 4.3766, 0.4439, 3.1937, 0.0253, 3.2841, 0.0649, 0.0751]}
      - {label: "(- - F)", method: mmtm, options: {modules: --F}, values: [0.8743, 2.5593, 0.5797, 3.1795, 0.0207, 2.0813, 0.0693, 0.0708, 1.0619, 3.8419, 0.7398, 3.1047, 0.0244, 3.669, 0.0658, 0.0686]}
      - {label: "(F F -)", method: mmtm, options: {modules: FF-}, values: [0.9199, 3.3279, 0.2792, 3.1689, 0.0213, 1.3248, 0.0696, 0.0661, 1.0592, 4.1632, 0.4205, 3.14, 0.025, 3.4385, 0.0661, 0.0782]}
      - {label: "(F - F)", method: mmtm, options: {modules: F-F}, values: [0.9601, 3.3041, 0.309, 3.1483, 0.0204, 1.5077, 0.071, 0.0648, 1.0994, 4.342, 0.3548, 3.1468, 0.0227, 4.342, 0.0658, 0.0771],
         notes: "its MH_04 e_ATE of the absolute trajectory and of the relative head are the same number (4.342), in no other row: one is likely copied from the other"}
      - {label: "(- F F)", method: mmtm, options: {modules: -FF}, values: [0.8609, 3.3352, 0.2897, 3.1997, 0.021, 1.8346, 0.0699, 0.0644, 1.0996, 3.4948, 0.3714, 3.1664, 0.0243, 3.4948, 0.0638, 0.0707],
         notes: "its MH_04 e_ATE of the absolute trajectory and of the relative head are the same number (3.4948), as in (F - F): one is likely copied from the other"}
      - {label: "(F F F)", method: mmtm, options: {modules: FFF}, notes: "table_results1's MMTM (3 modules) row, the same model, differs in three cells (MH_02 e_med,q, MH_04 e_med,p and e_med,q)", values: [0.8356, 2.9978, 0.5182, 3.1812, 0.0194, 1.9925, 0.068, 0.0601, 1.0997, 3.5267, 0.756, 3.1607, 0.0202, 2.9733, 0.0642, 0.08]}
  - label: table_results4
    title: "RPR_V-RPR_I fusion: median relative errors on EuRoC MAV, PennCOSYVIO and IndustryVI"
    task: rpr
    notes: "datasets per column; EuRoC trains on MH_01, MH_03, MH_05, V1_02, V2_01, V2_03 (the paper's text; vibench's rpr split default)"
    columns:
      - {dataset: euroc, sequence: MH_02, split: default, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {dataset: euroc, sequence: MH_02, split: default, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {dataset: euroc, sequence: MH_04, split: default, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {dataset: euroc, sequence: MH_04, split: default, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {dataset: euroc, sequence: V1_03, split: default, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {dataset: euroc, sequence: V1_03, split: default, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {dataset: euroc, sequence: V2_02, split: default, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {dataset: euroc, sequence: V2_02, split: default, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {dataset: euroc, sequence: V1_01, split: default, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {dataset: euroc, sequence: V1_01, split: default, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {dataset: penncosyvio, sequence: bf, split: fast, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {dataset: penncosyvio, sequence: bf, split: fast, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {dataset: penncosyvio, sequence: bs, split: slow, metric: rel, quantity: position, unit: m, header: "Δe_med,p"}
      - {dataset: penncosyvio, sequence: bs, split: slow, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q"}
      - {dataset: industryvi, sequence: test1, metric: rel, quantity: position, unit: m, header: "Δe_med,p", reproducible: false, reason: "the paper does not say which IndustryVI sequence trained its Test 1 / Test 2 columns (its IMUNet numbers match none of table_results3's train/test pairs)"}
      - {dataset: industryvi, sequence: test1, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q", reproducible: false, reason: "the paper does not say which IndustryVI sequence trained its Test 1 / Test 2 columns (its IMUNet numbers match none of table_results3's train/test pairs)"}
      - {dataset: industryvi, sequence: test2, metric: rel, quantity: position, unit: m, header: "Δe_med,p", reproducible: false, reason: "the paper does not say which IndustryVI sequence trained its Test 1 / Test 2 columns (its IMUNet numbers match none of table_results3's train/test pairs)"}
      - {dataset: industryvi, sequence: test2, metric: rel, quantity: orientation, unit: deg, header: "Δe_med,q", reproducible: false, reason: "the paper does not say which IndustryVI sequence trained its Test 1 / Test 2 columns (its IMUNet numbers match none of table_results3's train/test pairs)"}
    rows:
      - {label: "RPR_V: FlowNet", method: flownet, values: [0.0155, 0.013, 0.0223, 0.114, 0.0289, 0.359, 0.0277, 0.36, 0.0171, 0.215, 0.0256, 0.336, 0.0322, 0.505, 0.0261, 0.801, 0.0254, 0.864]}
      - {label: "RPR_I: IMUNet", method: imunet, values: [0.0222, 0.069, 0.0261, 0.084, 0.0306, 0.145, 0.032, 0.14, 0.0212, 0.082, 0.1091, 1.057, 0.0393, 0.571, 0.0295, 0.81, 0.029, 0.861]}
      - {label: "Late Fusion (concat)", method: concat, values: [0.0161, 0.103, 0.0247, 0.099, 0.0284, 0.211, 0.0286, 0.206, 0.0171, 0.121, 0.0257, 0.348, 0.0384, 0.479, 0.0278, 0.829, 0.0255, 0.865]}
      - {label: "Late Fusion (concat) + BiLSTM", method: concat-bilstm, values: [0.0137, 0.123, 0.0189, 0.122, 0.0261, 0.325, 0.0254, 0.33, 0.0159, 0.187, 0.0249, 0.328, 0.0353, 0.464, 0.0231, 0.779, 0.0201, 0.787]}
      - {label: "Late Fusion (SSF)", method: ssf, values: [0.0166, 0.079, 0.0234, 0.088, 0.0276, 0.2, 0.0273, 0.215, 0.016, 0.116, 0.0261, 0.343, 0.0371, 0.498, 0.0294, 0.86, 0.031, 0.886]}
      - {label: "Late Fusion (SSF) + BiLSTM", method: ssf-bilstm, values: [0.0137, 0.09, 0.0193, 0.088, 0.0271, 0.276, 0.0245, 0.28, 0.0152, 0.134, 0.026, 0.319, 0.0355, 0.442, 0.0282, 0.795, 0.0284, 0.783]}
      - {label: "MMTM", method: mmtm, options: {modules: FFF}, values: [0.0121, 0.073, 0.0181, 0.083, 0.0268, 0.185, 0.0222, 0.179, 0.0138, 0.107, 0.0255, 0.458, 0.0367, 0.697, 0.0256, 0.758, 0.0248, 0.86]}
  - label: table_results6
    title: "EuRoC MAV ATE of every sequence (cross-validated), against the literature"
    dataset: euroc
    task: rpr
    notes: "the paper's rows are cross-validated over the 11 sequences (each column: a split testing that sequence: the default split and its swap, or leave-one-out; the paper does not say which); literature rows are the cited works' published values"
    splits: [default, default-swapped, "loo-*"]
    columns:
      - {sequence: MH_01, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: MH_02, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: MH_03, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: MH_04, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: MH_05, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: V1_01, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: V1_02, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: V1_03, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: V2_01, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: V2_02, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
      - {sequence: V2_03, metric: ate, quantity: translation, unit: m, header: "e_ATE,p"}
    rows:
      - {label: "Hong et al.", literature: true, values: [0.14, 0.13, 0.2, 0.22, 0.2, 0.05, 0.07, 0.16, 0.04, 0.11, 0.17]}
      - {label: "SVO + MSF", literature: true, values: [0.14, 0.2, 0.48, 1.38, 0.51, 0.4, 0.63, null, 0.2, 0.37, null]}
      - {label: "OKVIS", literature: true, values: [0.16, 0.22, 0.24, 0.34, 0.47, 0.09, 0.2, 0.24, 0.13, 0.16, 0.29]}
      - {label: "ROVIO", literature: true, values: [0.21, 0.25, 0.25, 0.49, 0.52, 0.1, 0.1, 0.14, 0.12, 0.14, 0.14]}
      - {label: "VINS-monocular", literature: true, values: [0.27, 0.12, 0.13, 0.23, 0.35, 0.07, 0.1, 0.13, 0.08, 0.08, 0.21]}
      - {label: "SVO: monocular", literature: true, values: [0.17, 0.27, 0.43, 1.36, 0.51, 0.2, 0.47, null, 0.3, 0.47, null]}
      - {label: "SVO: monocular, edge", literature: true, values: [0.17, 0.27, 0.42, 1.0, 0.6, 0.22, 0.35, null, 0.26, 0.4, null]}
      - {label: "SVO: monocular, edge + prior", literature: true, values: [0.1, 0.12, 0.41, 0.43, 0.3, 0.07, 0.21, null, 0.11, 0.11, 1.08]}
      - {label: "SVO: monocular, BA", literature: true, values: [0.06, 0.07, null, 0.4, null, 0.05, null, null, null, null, null]}
      - {label: "DSO", literature: true, values: [0.05, 0.05, 0.18, 2.5, 0.11, 0.12, 0.11, 0.93, 0.04, 0.13, 0.16]}
      - {label: "VI-DSO", literature: true, values: [0.041, 0.041, 0.116, 0.129, 0.106, 0.057, 0.066, 0.095, 0.031, 0.06, 0.173]}
      - {label: "SVO: stereo", literature: true, values: [0.08, 0.08, 0.29, 2.67, 0.43, 0.05, 0.09, 0.36, 0.09, 0.52, null]}
      - {label: "ORB-SLAM (no LC)", literature: true, values: [0.03, 0.02, 0.02, 0.2, 0.19, 0.04, null, null, 0.02, 0.07, null]}
      - {label: "ORB-SLAM2", literature: true, values: [0.035, 0.018, 0.028, 0.119, 0.06, 0.035, 0.02, 0.048, 0.037, 0.035, null]}
      - {label: "LSD-SLAM: monocular, no LC", literature: true, values: [0.18, 0.56, 2.69, 2.13, 0.85, 1.24, 1.11, null, null, null, null]}
      - {label: "LSD-SLAM: stereo", literature: true, values: [null, null, null, null, 0.066, 0.074, 0.089, null, null, null, null]}
      - {label: "Qin et al.: stereo", literature: true, values: [0.54, 0.46, 0.33, 0.78, 0.5, 0.55, 0.23, null, 0.23, 0.2, null]}
      - {label: "Qin et al.: monocular+IMU", literature: true, values: [0.24, 0.18, 0.23, 0.39, 0.19, 0.1, 0.1, 0.11, 0.12, 0.1, 0.27]}
      - {label: "Qin et al.: stereo+IMU", literature: true, values: [0.18, 0.09, 0.17, 0.21, 0.25, 0.06, 0.09, 0.18, 0.06, 0.11, 0.26]}
      - {label: "Qin et al.", literature: true, values: [0.12, 0.12, 0.13, 0.18, 0.21, 0.068, 0.084, 0.19, 0.081, 0.16, null]}
      - {label: "Mu et a.", literature: true, values: [0.551, 0.402, 0.997, 0.704, 0.672, 0.521, 0.652, null, 0.232, 0.617, null]}
      - {label: "Feng et al.", literature: true, values: [0.111, 0.074, 0.173, 0.143, 0.205, 0.077, 0.143, 0.093, 0.082, 0.1, 0.233]}
      - {label: "IMUNet", method: imunet, values: [1.7606, 2.8277, 2.9113, 3.7231, 3.2198, 1.4714, 1.7456, 1.4709, 1.7779, 1.7878, 1.8935]}
      - {label: "FlowNet", method: flownet, values: [2.0312, 2.1546, 3.5234, 3.365, 2.9856, 1.792, 1.8673, 1.7761, 2.0221, 2.1203, 2.1952]}
      - {label: "Late Fusion (concat)", method: concat, values: [2.2651, 1.9991, 3.3241, 3.576, 2.8914, 1.7451, 1.7818, 1.3156, 1.8011, 1.7992, 1.9185]}
      - {label: "Late Fusion (concat) + BiLSTM", method: concat-bilstm, values: [2.182, 1.7792, 2.2406, 2.9761, 2.3476, 1.6782, 1.7009, 1.281, 1.7429, 1.7224, 1.8208]}
      - {label: "Late Fusion (SSF)", method: ssf, values: [2.2827, 1.9621, 3.5606, 3.5281, 3.0364, 1.6774, 1.7758, 1.3459, 1.7758, 1.8828, 1.9256]}
      - {label: "Late Fusion (SSF) + BiLSTM", method: ssf-bilstm, values: [2.011, 1.8171, 2.5411, 3.1201, 2.5431, 1.5901, 1.6906, 1.2134, 1.7123, 1.7601, 1.8567]}
      - {label: "MMTM (3 modules)", method: mmtm, options: {modules: FFF}, values: [1.874, 1.7541, 1.9451, 2.6712, 2.1182, 1.6002, 1.6321, 1.2998, 1.7001, 1.7866, 1.8012]}
