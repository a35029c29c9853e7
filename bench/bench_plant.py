#!/usr/bin/env python3
"""Plant benchmark: real-time factor and speed-up over solve_ivp (same run).

Same code as `emb-hil bench plant`; arguments are passed through, e.g.
    python bench/bench_plant.py --repeats 7 --json out/bench_plant.json
"""

import sys

from hil.benchmarks.plant import main

if __name__ == "__main__":
    sys.exit(main())
