"""bench/report's parts: running the benchmarks (runner), what each area
runs and reads back (areas_*), the statistics (stats), the report
(render, plots) and the comparison with an earlier one (compare)."""
