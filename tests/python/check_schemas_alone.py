"""Checks that each channel's schema in an evolve log is self-contained, as MCAP viewers (Foxglove,
Lichtblick) need: a descriptor pool built from that schema's FileDescriptorSet alone decodes
every message of the channel, with no other schema and no mfea-rl code.

    check_schemas_alone.py evolve.mcap

Prints a JSON object: messages decoded per topic.
"""

import json
import sys

from google.protobuf import descriptor_pool, message_factory
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.reader import make_reader


def main():
    decoded = {}
    classes = {}
    with open(sys.argv[1], "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if schema.id not in classes:
                pool = descriptor_pool.DescriptorPool()  # a fresh pool per schema: nothing shared
                for file in FileDescriptorSet.FromString(schema.data).file:
                    pool.Add(file)
                classes[schema.id] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
            classes[schema.id].FromString(message.data)
            decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
    print(json.dumps(decoded, sort_keys=True))


if __name__ == "__main__":
    main()
