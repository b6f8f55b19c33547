"""The idle guard the peer benchmarks share: CPU snapshots from /proc/stat and a gate
that waits for a quiet machine before each repeat and rejects contended repeats."""
import os
import time


def cpu_snapshot():
    """(system busy s, system steal s, own process cpu s) from /proc/stat."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:9]]
    hz = os.sysconf("SC_CLK_TCK")
    busy = (sum(v) - v[3] - v[4] - v[7]) / hz  # user+nice+system+irq+softirq
    return busy, v[7] / hz, time.process_time()


def contention(s0, s1, elapsed):
    """Cores' worth of CPU used by OTHER processes (and steal) during a repeat."""
    return {
        "others_busy_cores": max(0.0, ((s1[0] - s0[0]) - (s1[2] - s0[2])) / elapsed),
        "steal_cores": (s1[1] - s0[1]) / elapsed,
        "own_cpu_cores": (s1[2] - s0[2]) / elapsed,
    }

class Gate:
    """Keeps repeats clean on a shared machine: before a repeat, wait (bounded by
    a total budget) until other processes use < max_others cores; after it, reject
    the repeat if others used >= max_others cores (at most max_rejects per config)."""

    def __init__(self, max_others, idle_budget, max_rejects):
        self.max_others = max_others
        self.budget = idle_budget
        self.max_rejects = max_rejects
        self.waited = 0.0

    def wait_quiet(self, quiet_s=1.0, poll=0.5):
        ok = 0.0
        b0 = cpu_snapshot()
        while self.waited < self.budget:
            time.sleep(poll)
            self.waited += poll
            b1 = cpu_snapshot()
            others = ((b1[0] - b0[0]) - (b1[2] - b0[2])) / poll
            b0 = b1
            ok = ok + poll if others < self.max_others else 0.0
            if ok >= quiet_s:
                return

    def repeats(self, n, one):
        """Call one() -> record dict until n records are accepted; returns (accepted, rejected)."""
        reps, rejected = [], []
        while len(reps) < n:
            self.wait_quiet()
            rec = one()
            bad = rec["others_busy_cores"] >= self.max_others
            if bad and len(rejected) < self.max_rejects and self.waited < self.budget:
                rejected.append(rec)
                continue
            rec["contended"] = bad
            reps.append(rec)
        return reps, rejected
