"""finbench analysis: recordings reader, cycles, power, dataset, forward models, inverse search, reports."""
