"""Training and prediction: loops, devices, checkpoints, run directories."""
