"""Writes the Fleet API's protobuf descriptors, as compiled into the flwr wheel, to a
FileDescriptorSet (the .proto files are not in the sdist; the wheel carries them compiled)."""

import importlib
import sys

from google.protobuf import descriptor_pb2

import flwr

# Every file the Fleet API's messages reach, dependencies first.
FILES = ["node", "error", "recorddict", "transport", "message", "heartbeat", "run", "fab", "fleet"]

fds = descriptor_pb2.FileDescriptorSet()
for name in FILES:
    module = importlib.import_module(f"flwr.proto.{name}_pb2")
    fds.file.append(descriptor_pb2.FileDescriptorProto.FromString(module.DESCRIPTOR.serialized_pb))
with open(sys.argv[1], "wb") as out:
    out.write(fds.SerializeToString())
print(flwr.__version__)
