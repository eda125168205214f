"""Benchmarks: accuracy against the peers (paper Table 3) and speed. Scripts print numbers;
no test asserts a speed."""
