"""adapters.base.cpu_seconds: the CPU cost of a run, a subprocess engine's system time included."""
import resource
import subprocess
import sys

from adapters.base import cpu_seconds

# a child that spends nearly all its time in the kernel: one-byte writes to /dev/null
SYSCALL_HEAVY = ("import os\nfd = os.open('/dev/null', os.O_WRONLY)\n"
                 "for _ in range(400000):\n    os.write(fd, b'x')\n")


def test_counts_a_waited_for_childs_user_and_system_time():
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = cpu_seconds()
    subprocess.run([sys.executable, "-c", SYSCALL_HEAVY], check=True)
    used = cpu_seconds() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    child_user = after.ru_utime - before.ru_utime
    child_system = after.ru_stime - before.ru_stime
    assert child_system > 0.01                       # the child did spend system time
    # user time alone (the old measure) would leave the child's system time out
    assert used >= child_user + child_system - 1e-6


def test_counts_this_processs_own_work():
    start = cpu_seconds()
    total = 0
    for i in range(2_000_000):
        total += i * i
    assert cpu_seconds() - start > 0.01 and total > 0
