"""Log writers: columnar (CSV/Parquet) and, later, tlog."""
