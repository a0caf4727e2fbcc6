# Figure 2 of the paper: FP32 against 4-bit (NF4), "approximately 75% lower memory usage".
memory_saving: {expected: 0.75, tolerance: 0.05}
