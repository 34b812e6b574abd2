"""Benchmarks: `expertnav bench sim` (env-steps/s vs IR-SIM) and `expertnav bench train`."""
