"""The sweep layer: sweep files (`spec`), the Dask engine (`engine`), the Parquet store
(`store`) and the paired statistics (`report`). Imports everything below the CLI.
"""
