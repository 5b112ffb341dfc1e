"""Full-pipeline benchmark (issue 7); the same as `school bench`, with the same options.

    python scripts/bench.py [--swimmers 1000 10000 100000] [--points 1000000] [--json bench-results/bench.json]
"""

import sys

from school.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
