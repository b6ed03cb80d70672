"""Datasets: the registry (datasets.yaml), readers of the real datasets, the synthetic generator,
training samples and image corruptions."""
