"""Golden values for falltool's Flower object writer (src/fl/flower/objects.rs): a reply message
built by flwr itself, every object id of its tree, and np.save's bytes of its arrays.
  /var/tmp/venv-flwr/bin/python flower/proto-gen/golden_objects.py > cli-tests/fixtures/flower_objects.json
"""

import base64
import io
import json

import flwr
import numpy as np
from flwr.app import Array, ArrayRecord, ConfigRecord, Metadata, MetricRecord, RecordDict
from flwr.app.message import make_message
from flwr.supercore.inflatable.inflatable_object import get_all_nested_objects, get_object_tree

arrays = {
    "lstm0.w_ih": (np.arange(12, dtype=np.float32).reshape(3, 4) * 0.5 - 1.0),
    "lstm0.b": np.zeros(4, dtype=np.float32),
    # Equal to lstm0.b: one object, listed once in the ArrayRecord's head.
    "dense.b": np.zeros(4, dtype=np.float32),
    "dense.w": np.array([[1e-7, -3.25], [np.pi, 2.0**-140]], dtype=np.float32),
}
content = RecordDict(
    {
        "arrays": ArrayRecord({k: Array(v) for k, v in arrays.items()}),
        "metrics": MetricRecord({"num-examples": 1234, "train-loss": 0.0123456789}),
        "client": ConfigRecord({"subject": "SA07", "client-index": 3}),
    }
)
metadata = Metadata(
    run_id=987654321,
    message_id="",
    src_node_id=1234567890123,
    dst_node_id=1,
    reply_to_message_id="a" * 64,
    group_id="2",
    created_at=1766059200.125,
    ttl=3599.5,
    message_type="train",
    src_task_id=11,
    dst_task_id=22,
)
message = make_message(metadata=metadata, content=content)
objects = get_all_nested_objects(message)


def tree(t):
    return {"id": t.object_id, "children": [tree(c) for c in t.children]}


def npy(a):
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return base64.b64encode(buf.getvalue()).decode()


# A node key as flwr serializes it (PKCS#8 private, SubjectPublicKeyInfo public PEM).
from cryptography.hazmat.primitives.asymmetric import ec
from flwr.supercore.primitives.asymmetric import private_key_to_bytes, public_key_to_bytes

node_key = ec.derive_private_key(0x0123456789ABCDEF0123456789ABCDEF, ec.SECP384R1())

print(
    json.dumps(
        {
            "flwr": flwr.__version__,
            "node_key": {
                "private_pem": private_key_to_bytes(node_key).decode(),
                "public_pem": public_key_to_bytes(node_key.public_key()).decode(),
            },
            "metadata": {
                "run_id": metadata.run_id,
                "src_node_id": metadata.src_node_id,
                "dst_node_id": metadata.dst_node_id,
                "reply_to_message_id": metadata.reply_to_message_id,
                "group_id": metadata.group_id,
                "created_at": metadata.created_at,
                "ttl": metadata.ttl,
                "message_type": metadata.message_type,
                "src_task_id": 11,
                "dst_task_id": 22,
            },
            "arrays": [
                {"name": k, "shape": list(v.shape), "values": [float(x) for x in v.ravel()], "npy": npy(v)}
                for k, v in arrays.items()
            ],
            "message_id": message.object_id,
            "tree": tree(get_object_tree(message)),
            "object_ids": list(objects.keys()),
        },
        indent=1,
    )
)
