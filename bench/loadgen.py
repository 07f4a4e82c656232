"""The load generator of issue 35 as a command: CPU, memory bandwidth, disk and network load,
each an ordinary process at normal priority, optionally confined to given CPUs. The logic is
``hil_tools.machine.loadgen`` (also what ``scripts/rt_check --load`` runs beside its floor).

    python bench/loadgen.py --kinds cpu,mem,disk,net [--cpus 0] [--workers 1] [--seconds 30]
"""

from __future__ import annotations

from hil_tools.machine.loadgen import main

if __name__ == "__main__":
    raise SystemExit(main())
