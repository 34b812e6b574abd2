"""Experiments: evaluation (Tables 4-5, Figures 4-5), Figures 6-7, reports, the paper's numbers,
the main job and `reproduce`."""
