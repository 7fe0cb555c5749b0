"""The benchmark report (python3 -m bench.report, from the repository's
root; __main__.py): its parts: running the benchmarks (runner), what each area
runs and reads back (areas_*), the statistics (stats), the report
(render, plots) and the comparison with an earlier one (compare)."""
