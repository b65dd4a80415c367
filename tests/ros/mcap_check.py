"""Reads an Argus mission recording with the Python MCAP reader and decodes it with rosbags,
using only the schemas embedded in the file: prints, as JSON, every topic with its schema and
message count, and one decoded message (a few fields) per schema.
Usage: mcap_check.py FILE.mcap
"""
import json
import sys
from collections import Counter

from mcap.reader import make_reader
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

SEPARATOR = "=" * 80 + "\n"


def register(store, name, schema_text):
    """Registers a ros2msg schema (the type, then `MSG: pkg/Name` sections) in `store`."""
    types = {}
    parts = schema_text.split(SEPARATOR)
    types.update(get_types_from_msg(parts[0], name))
    for part in parts[1:]:
        header, _, body = part.partition("\n")
        assert header.startswith("MSG: "), header
        pkg, _, msg = header[5:].strip().partition("/")
        types.update(get_types_from_msg(body, f"{pkg}/msg/{msg}"))
    store.register(types)


def brief(msg):
    """A few fields of a decoded message, for the report."""
    out = {}
    for field in getattr(msg, "__dataclass_fields__", {}):
        value = getattr(msg, field)
        if isinstance(value, (int, float, str, bool)):
            out[field] = value
        elif hasattr(value, "__len__"):
            out[field] = f"<{len(value)} items>"
        else:
            out[field] = type(value).__name__
    return out


store = get_typestore(Stores.EMPTY)
counts, schemas, decoded = Counter(), {}, {}
tf = None  # the first /tf message: parent frame, and each child frame's translation
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    for schema, channel, message in reader.iter_messages():
        counts[channel.topic] += 1
        schemas[channel.topic] = schema.name
        assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
        if schema.name not in decoded:
            if schema.name not in store.types:
                register(store, schema.name, schema.data.decode())
            msg = store.deserialize_cdr(message.data, schema.name)
            # Serializing it again must give the very bytes Argus wrote.
            assert bytes(store.serialize_cdr(msg, schema.name)) == message.data, schema.name
            decoded[schema.name] = {"topic": channel.topic, "fields": brief(msg)}
        if channel.topic == "/tf" and tf is None:
            msg = store.deserialize_cdr(message.data, schema.name)
            tf = {t.child_frame_id: {"parent": t.header.frame_id,
                                     "xyz": [t.transform.translation.x, t.transform.translation.y,
                                             t.transform.translation.z]}
                  for t in msg.transforms}
print(json.dumps({"topics": {t: {"schema": schemas[t], "count": counts[t]} for t in sorted(counts)},
                  "decoded": decoded, "tf": tf}))
