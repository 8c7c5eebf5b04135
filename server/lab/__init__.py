"""Offline research on the deliberation package: episodes in the simulator, training,
the paper's evaluation and its statistics, convergence, simulated operators. Nothing here
runs in the console; ``hri-console train`` and ``evaluate`` and the benchmarks use it."""
