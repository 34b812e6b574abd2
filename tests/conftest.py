import os

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import torch  # noqa: E402

# As the trainer does before any multi-threaded work: torch's pool threads copy the flag when they
# start, and an agent falls back to one thread where they would keep denormal numbers
# (expertnav.core.agents.threads.workers_flush_denormals).
torch.set_flush_denormal(True)
