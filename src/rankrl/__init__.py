"""rankrl: robot reward learning from vision-language-model rankings."""

import os

# torch's OpenMP runtime (libgomp) spins 300,000 times before a waiting thread sleeps.  On a
# machine shared with other busy processes (two runs, or a run beside a test suite) a
# multi-threaded run then spends its time slices spinning: its SAC updates ran 2-3x slower
# than on one thread.  A short spin keeps nearly all of the multi-thread speed on free cores
# and one thread's speed under load (docs/sac.md, "Threads").  It must be set before torch
# loads libgomp, so it lives here; a user's own setting wins.
if "OMP_WAIT_POLICY" not in os.environ:
    os.environ.setdefault("GOMP_SPINCOUNT", "1000")

__version__ = "0.1.0"
