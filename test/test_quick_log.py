"""QuickLog: the filter's per-decision log line, without rclpy's caller lookup.

In a process of its own: the line must look like rclpy's (level, time, logger name), name its
caller's function, file and line like rclpy's, reach /rosout, and obey the logger's level.
"""

import subprocess
import sys

SCRIPT = r"""
import sys, time
import rclpy
from rclpy.node import Node
from rcl_interfaces.msg import Log
from salt_ros.ros.common import QuickLog
rclpy.init()
node = Node("quick_log_probe")
heard = []
sub = Node("quick_log_listener")
sub.create_subscription(Log, "/rosout", heard.append, 100)
log = QuickLog(node)

def decide():
    log.info("'r-1': APPROVED ('because')")  # QUICK_LINE

end = time.monotonic() + 5
while time.monotonic() < end and sub.count_publishers("/rosout") < 1:
    rclpy.spin_once(sub, timeout_sec=0.1)
decide()
node.get_logger().info("rclpy's own")
node.get_logger().set_level(rclpy.logging.LoggingSeverity.WARN)
log.info("below the level")
log.error("an error line")
end = time.monotonic() + 5
while time.monotonic() < end and len([m for m in heard if m.name == "quick_log_probe"]) < 3:
    rclpy.spin_once(sub, timeout_sec=0.1)
for m in heard:
    if m.name == "quick_log_probe":
        print("ROSOUT", m.level, m.msg, m.function, m.file.rsplit("/", 1)[-1], m.line, flush=True)
"""


def test_quick_log_lines_look_like_rclpys_reach_rosout_and_obey_the_level(tmp_path):
    script = tmp_path / "probe.py"
    script.write_text(SCRIPT)
    line = next(i for i, s in enumerate(SCRIPT.splitlines(), 1) if "QUICK_LINE" in s)
    r = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=60, check=False
    )
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "[INFO] [" in out and "[quick_log_probe]: 'r-1': APPROVED ('because')" in out, out
    assert "[ERROR] [" in out and "[quick_log_probe]: an error line" in out, out
    assert "below the level" not in out, out
    rosout = [x.split(" ", 2) for x in r.stdout.splitlines() if x.startswith("ROSOUT")]
    assert [row[1] for row in rosout] == ["20", "20", "40"], rosout
    # the caller rclpy would have named: the function, the file and the line of the call
    assert rosout[0][2] == f"'r-1': APPROVED ('because') decide probe.py {line}", rosout


def test_goal_ids_print_as_numpy_prints_them_and_other_arrays_are_numpys(tmp_path):
    """quick_goal_ids, in a process of its own (it changes how that process prints arrays)."""
    probe = r"""
import numpy as np
rng = np.random.default_rng(0)
ids = [rng.integers(0, 256, 16, dtype=np.uint8) for _ in range(2000)]
ids += [np.zeros(16, np.uint8), np.full(16, 255, np.uint8), np.arange(16, dtype=np.uint8)]
others = [np.arange(16), np.zeros(15, np.uint8), np.zeros((4, 4), np.uint8), np.linspace(0, 1, 7)]
before = [str(a) for a in ids + others]
from salt_ros.ros.common import quick_goal_ids
assert quick_goal_ids()
after = [str(a) for a in ids + others]
assert after == before, next((b, a) for b, a in zip(before, after) if a != b)
assert "{0}".format(ids[0]) == before[0]
print("same", len(after))
"""
    r = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=60, check=False
    )
    assert r.returncode == 0 and "same 2007" in r.stdout, r.stdout + r.stderr
