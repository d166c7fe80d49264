"""rasec-opt: energy-constrained active palpation planning."""
