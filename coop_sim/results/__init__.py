"""Results: the in-memory recorder, run metrics, the run result and its Parquet files."""
