"""Campaigns: many independent runs of the twin on Dask, results in a Parquet store.

- ``definition``: what a study is (records, configurations, seeds, plant draws, twin options);
- ``runs``: its expansion into runs, each with a deterministic key;
- ``references``: the records, prepared once in the client;
- ``task``: one run on a worker, returning a flat row of configuration and metrics;
- ``store``: the results folder (one Parquet file per run, failures beside them);
- ``engine``: the Dask client side (submit, collect, write as each run finishes).
"""
