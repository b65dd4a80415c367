"""Decodes a running mission's argus_msgs topics through the Python types that
scripts/build_msgs.sh generates (rclpy on Fast DDS, from the pip ros-kilted wheels):
/world/metrics (argus_msgs/msg/MissionMetrics) and /uav_0/inbox (argus_msgs/msg/Inbox, with
its nested MapTiles and Sighting). Run inside the mission's network namespace, with the
environment of <prefix>/setup.sh. Prints one JSON object and exits 0 once it has three metrics
samples and one inbox; exits 1 after the timeout otherwise.
Usage: argus_msgs_probe.py [TIMEOUT_S]
"""
import json
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from argus_msgs.msg import Inbox, MissionMetrics

timeout = float(sys.argv[1]) if len(sys.argv) > 1 else 30.0
rclpy.init()
node = rclpy.create_node("argus_msgs_probe")
metrics, inboxes = [], []
node.create_subscription(MissionMetrics, "/world/metrics",
                         lambda m: metrics.append({"mission_id": m.mission_id, "step": m.step,
                                                   "eta": m.eta, "auth": len(m.auth)}),
                         QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
node.create_subscription(Inbox, "/uav_0/inbox",
                         lambda m: inboxes.append({"uav": m.uav, "step": m.step,
                                                   "deltas": len(m.deltas),
                                                   "tiles": sum(len(d.tile_ids) for d in m.deltas),
                                                   "stamps": sum(len(d.stamps) for d in m.deltas),
                                                   "masked": sum(bin(k).count("1") for d in m.deltas
                                                                 for k in d.tile_masks)}),
                         QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT))
deadline = time.monotonic() + timeout
while time.monotonic() < deadline and (len(metrics) < 3 or not inboxes):
    rclpy.spin_once(node, timeout_sec=0.1)
print(json.dumps({"metrics": metrics[:5], "inboxes": inboxes[:5]}))
node.destroy_node()
rclpy.shutdown()
sys.exit(0 if len(metrics) >= 3 and inboxes else 1)
