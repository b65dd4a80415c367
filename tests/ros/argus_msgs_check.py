"""Checks the argus_msgs Python types built by scripts/build_msgs.sh (rosidl, from the pip
ros-kilted wheels): imports every generated message type, builds one MissionMetrics and one
MapTiles, serializes each with rclpy.serialization (CDR, as on the wire) and deserializes it
back. Prints one JSON object {"ok": true, "types": [...], "bytes": {type: CDR size}} and exits 0;
exits 1 (with "ok": false and the error) on any failure.
Usage: . target/argus_msgs_install/setup.sh && .venv-msgs/bin/python tests/ros/argus_msgs_check.py
"""
import json
import sys
import traceback


def check():
    from rclpy.serialization import deserialize_message, serialize_message
    from argus_msgs import msg

    names = ["Inbox", "MapTiles", "MissionMetrics", "MissionSpec", "Sensing", "Sighting",
             "TargetStates", "UavAction"]
    types = {n: getattr(msg, n) for n in names}
    for t in types.values():
        t()  # every type constructs with its defaults

    metrics = msg.MissionMetrics(mission_id=2**64 - 3, step=4242, eta=0.8125, sigma=1.5e-3,
                                 beta=-2.25, auth=list(range(200, 216)))
    tiles = msg.MapTiles(
        mission_id=7, from_uav=3, incarnation=2**40 + 1, step=99, version=12,
        tile_ids=[0, 5, 17], tile_masks=[0xFFFF, 0x0001, 0x8421], stamps=list(range(16 + 1 + 4)),
        uav_sightings=[msg.Sighting(id=1, step=98, x=-4, y=10)],
        target_sightings=[msg.Sighting(id=0, step=99, x=3, y=-7),
                          msg.Sighting(id=2, step=97, x=0, y=0)],
        auth=[0xA5] * 16)

    sizes = {}
    for name, m in (("MissionMetrics", metrics), ("MapTiles", tiles)):
        data = serialize_message(m)
        back = deserialize_message(data, type(m))
        if back != m:
            raise AssertionError(f"{name} changed in the round trip: {m!r} -> {back!r}")
        sizes[name] = len(data)
    if [(s.id, s.x, s.y) for s in back.target_sightings] != [(0, 3, -7), (2, 0, 0)]:
        raise AssertionError("MapTiles lost its nested Sightings")
    return {"ok": True, "types": [f"argus_msgs/msg/{n}" for n in names], "bytes": sizes}


def main():
    try:
        result = check()
    except Exception as e:  # any failure, including an import error
        print(json.dumps({"ok": False, "error": f"{type(e).__name__}: {e}"}))
        traceback.print_exc(file=sys.stderr)
        return 1
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
