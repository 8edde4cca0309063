"""Reading and writing datasets (HDF5 schema ``dlonid.dataset`` v1): the only I/O for them."""

from dlonid.dataset.checkpoint import TrajectoryStore
from dlonid.dataset.schema import (
    INPUT_NAMES,
    MAX_DATASET_BYTES,
    SCHEMA,
    SCHEMA_VERSION,
    SPLIT_NAMES,
    Dataset,
    assign_splits,
    output_names,
    read_dataset,
    write_dataset,
)

__all__ = [
    "INPUT_NAMES", "MAX_DATASET_BYTES", "SCHEMA", "SCHEMA_VERSION", "SPLIT_NAMES", "Dataset",
    "TrajectoryStore", "assign_splits", "output_names", "read_dataset", "write_dataset",
]
