"""A real ROS 2 stack (rclpy on Fast DDS, from the pip ros-kilted wheels) looking at a running
Argus mission: the nodes it lists, the topics with their types, the score it receives, the
nodes' logs on /rosout and world_node's parameters (listed, read, and a write refused).

Run inside the mission's network namespace. Prints one JSON object and exits 0 when it has
seen every node (world_node, target_sim_node, uav_node in /uav_0../uav_{N-1}), the topics with
their types, at least three /world/score messages, /rosout lines of world_node, of a uav_node
and of target_sim_node, and world_node's parameters; exits 1 (with what is missing) after the timeout
otherwise.
Usage: rclpy_probe.py UAVS [TIMEOUT_S]
"""
import json
import sys
import time

import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rcl_interfaces.msg import Log, Parameter, ParameterValue, ParameterType
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from std_msgs.msg import Float64MultiArray

uavs = int(sys.argv[1])
timeout = float(sys.argv[2]) if len(sys.argv) > 2 else 30.0

want_nodes = {("/", "world_node"), ("/", "target_sim_node")} | {
    (f"/uav_{i}", "uav_node") for i in range(uavs)
}
want_topics = {
    "/argus/mission": "argus_msgs/msg/MissionSpec",
    "/world/metrics": "argus_msgs/msg/MissionMetrics",
    "/world/score": "std_msgs/msg/Float64MultiArray",
    "/targets/states": "argus_msgs/msg/TargetStates",
}
for i in range(uavs):
    want_topics[f"/uav_{i}/sensing"] = "argus_msgs/msg/Sensing"
    want_topics[f"/uav_{i}/inbox"] = "argus_msgs/msg/Inbox"
    want_topics[f"/uav_{i}/map_tiles"] = "argus_msgs/msg/MapTiles"
    want_topics[f"/uav_{i}/action"] = "argus_msgs/msg/UavAction"

rclpy.init()
node = rclpy.create_node("argus_probe")
scores = []
missions = set()
qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
node.create_subscription(Float64MultiArray, "/world/score", lambda m: (scores.append(list(m.data)), missions.add(m.layout.dim[0].label)), qos)

loggers = {}
want_loggers = ("world_node", "uav_node", "target_sim_node")
# /rosout's writers are transient-local (the last line of each, kept 10 s): a transient-local
# reader also gets a node's line written before the probe matched it, such as
# target_sim_node's one "joined the mission".
rosout_qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
node.create_subscription(Log, "/rosout", lambda m: loggers.setdefault(m.name, m.msg), rosout_qos)


def call(client, request, wait=5.0):
    """One service call, spinning until it answers (None if it does not)."""
    if not client.wait_for_service(timeout_sec=wait):
        return None
    future = client.call_async(request)
    until = time.monotonic() + wait
    while not future.done() and time.monotonic() < until:
        rclpy.spin_once(node, timeout_sec=0.05)
    return future.result() if future.done() else None


def value(v):
    """A ParameterValue as a Python value."""
    return {ParameterType.PARAMETER_BOOL: v.bool_value, ParameterType.PARAMETER_INTEGER: v.integer_value,
            ParameterType.PARAMETER_DOUBLE: v.double_value,
            ParameterType.PARAMETER_STRING: v.string_value}.get(v.type)


parameters, refused = None, None
list_client = node.create_client(ListParameters, "/world_node/list_parameters")
get_client = node.create_client(GetParameters, "/world_node/get_parameters")
set_client = node.create_client(SetParameters, "/world_node/set_parameters")

seen_nodes, seen_topics = set(), {}
deadline = time.monotonic() + timeout
while time.monotonic() < deadline:
    rclpy.spin_once(node, timeout_sec=0.1)
    seen_nodes |= {(ns, n) for n, ns in node.get_node_names_and_namespaces()}
    for name, types in node.get_topic_names_and_types():
        seen_topics[name] = types
    topics_ok = all(t in seen_topics.get(n, []) for n, t in want_topics.items())
    if parameters is None and ("/", "world_node") in seen_nodes:
        listed = call(list_client, ListParameters.Request())
        if listed is not None:
            names = list(listed.result.names)
            got = call(get_client, GetParameters.Request(names=names))
            if got is not None:
                parameters = {n: value(v) for n, v in zip(names, got.values)}
                change = Parameter(name="uavs", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=99))
                answer = call(set_client, SetParameters.Request(parameters=[change]))
                refused = None if answer is None else {"successful": answer.results[0].successful,
                                                       "reason": answer.results[0].reason}
    logs_ok = all(n in loggers for n in want_loggers)
    if want_nodes <= seen_nodes and topics_ok and len(scores) >= 3 and logs_ok and parameters is not None:
        break

missing_nodes = sorted(f"{ns.rstrip('/')}/{n}" for ns, n in want_nodes - seen_nodes)
missing_loggers = [n for n in want_loggers if n not in loggers]
missing_topics = sorted(
    f"{n} ({t})" for n, t in want_topics.items() if t not in seen_topics.get(n, [])
)
result = {
    "nodes": sorted(f"{ns.rstrip('/')}/{n}" for ns, n in seen_nodes),
    "topics": {n: seen_topics[n] for n in sorted(seen_topics)},
    "scores": scores[:5],
    "missions": sorted(missions),
    "loggers": loggers,
    "parameters": parameters,
    "set_refused": refused,
    "missing_nodes": missing_nodes,
    "missing_topics": missing_topics,
    "missing_loggers": missing_loggers,
}
print(json.dumps(result))
node.destroy_node()
rclpy.shutdown()
ok = not missing_nodes and not missing_topics and len(scores) >= 3
sys.exit(0 if ok and not missing_loggers and parameters is not None else 1)
