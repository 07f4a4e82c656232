"""Self and inclusive shares of a py-spy raw profile (``py-spy record -f raw``), by function.

Usage: python bench/pyspy_aggregate.py PROFILE.txt [N]
The services thread (parameter services, blocked in its wait set) is left out.
"""

from __future__ import annotations

import collections
import re
import sys


def main() -> None:
    path = sys.argv[1]
    top = int(sys.argv[2]) if len(sys.argv) > 2 else 30
    total = 0
    own: collections.Counter[str] = collections.Counter()
    incl: collections.Counter[str] = collections.Counter()
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            stack, _, count = line.rstrip().rpartition(" ")
            if not stack:
                continue
            n, frames = int(count), stack.split(";")
            if "services" in frames[0]:
                continue
            total += n
            names = [re.sub(r":\d+\)$", ")", f) for f in frames]
            own[names[-1]] += n
            for name in set(names):
                incl[name] += n
    print(f"samples {total}")
    for name, n in own.most_common(top):
        print(f"{100 * n / total:5.1f} % self  {name[:140]}")
    print()
    for name, n in incl.most_common(2 * top):
        print(f"{100 * n / total:5.1f} % incl  {name[:140]}")


if __name__ == "__main__":
    main()
