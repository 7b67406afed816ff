"""Studies built on the API: MJCF-vs-ODE validation, Table 2, fault campaigns, benchmarks."""
