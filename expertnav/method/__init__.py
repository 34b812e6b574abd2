"""The paper's method, plugged into the core: demos -> features (eqs 6-9) -> rewards (eqs 10-14, 18),
and the expert buffer E with the batch mixed from H and E (section 4.2)."""
