"""NodeGraph's process handling, without ROS: a process that ignores SIGINT and SIGTERM is killed,
and the stacks it printed on the way (SIGUSR1, as every node's executable does) say where it hung."""
import subprocess
import sys

from nao_cpg.graph import NodeGraph

STUBBORN = """
import faulthandler, signal, time
faulthandler.register(signal.SIGUSR1, all_threads=True)
for s in (signal.SIGINT, signal.SIGTERM):
    signal.signal(s, signal.SIG_IGN)
print("ready", flush=True)
def hangs_here():
    time.sleep(600)
hangs_here()
"""


def test_a_process_that_ignores_sigint_and_sigterm_prints_its_stacks_and_is_killed():
    proc = subprocess.Popen([sys.executable, "-c", STUBBORN], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        assert NodeGraph.end(proc, timeout=0.5) == -9
        said = proc.stdout.read()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "in hangs_here" in said, said
