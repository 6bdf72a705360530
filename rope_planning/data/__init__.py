"""Datasets: collection from the simulator, on-disk format, loading and validation."""

from rope_planning.data.collect import CollectConfig, collect_dataset
from rope_planning.data.dataset import Dataset, ValidationReport, load_dataset, validate_dataset
from rope_planning.data.dataset_format import DatasetError

__all__ = ["CollectConfig", "Dataset", "DatasetError", "ValidationReport", "collect_dataset", "load_dataset",
           "validate_dataset"]
