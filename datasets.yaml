# vibench dataset registry.
#
# Each entry names a loader (registered by a plugin through `register_datasets`), the root folder
# (`${VIBENCH_DATA}` is expanded; default ~/.vibench/data/<name>), sequences, sensor rates and the
# train/validation/test splits per task. The dataset readers (EuRoC MAV, PennCOSYVIO, IndustryVI)
# and the synthetic generator arrive with the datasets release; until then the evaluator needs no
# entry here: `vibench eval` reads trajectory files directly.
version: 1
datasets: {}
