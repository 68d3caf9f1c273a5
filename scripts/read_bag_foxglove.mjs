// Reads an MCAP file the way Foxglove and Lichtblick load one: @mcap/core's indexed reader
// (summary, chunk indexes, zstd/lz4 through @mcap/support), each channel's ros2msg schema parsed
// by @foxglove/rosmsg and every message decoded by @foxglove/rosmsg2-serialization, the
// viewers' own libraries. Prints JSON: messages decoded per topic, the schema encodings, and
// for foxglove_msgs/msg/ImageAnnotations and sensor_msgs/msg/CompressedImage the stamps the
// Image panel matches annotations to frames by.
//
//   NODE_PATH=/var/tmp/foxglove-readers/node_modules node scripts/read_bag_foxglove.mjs FILE.mcap
//   (.ci/setup installs the pinned packages there)
import { open } from "node:fs/promises";
import { createRequire } from "node:module";

const require = createRequire(process.env.NODE_PATH ? `${process.env.NODE_PATH}/` : import.meta.url);
const { McapIndexedReader } = require("@mcap/core");
const { loadDecompressHandlers } = require("@mcap/support");
const { parse } = require("@foxglove/rosmsg");
const { MessageReader } = require("@foxglove/rosmsg2-serialization");

const stampNs = (t) => BigInt(t.sec) * 1000000000n + BigInt(t.nanosec ?? t.nsec ?? 0);

async function main() {
  const handle = await open(process.argv[2], "r");
  const size = (await handle.stat()).size;
  const readable = {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      await handle.read(buf, 0, Number(length), Number(offset));
      return buf;
    },
  };
  const reader = await McapIndexedReader.Initialize({
    readable,
    decompressHandlers: await loadDecompressHandlers(),
  });
  const readers = new Map();
  const encodings = new Set();
  for (const [id, channel] of reader.channelsById) {
    const schema = reader.schemasById.get(channel.schemaId);
    encodings.add(`${channel.messageEncoding}/${schema.encoding}`);
    const text = new TextDecoder().decode(schema.data);
    readers.set(id, { topic: channel.topic, type: schema.name, reader: new MessageReader(parse(text, { ros2: true })) });
  }
  const counts = {};
  const frames = [];
  const annotations = [];
  for await (const message of reader.readMessages()) {
    const r = readers.get(message.channelId);
    const value = r.reader.readMessage(message.data);
    counts[r.topic] = (counts[r.topic] ?? 0) + 1;
    if (r.type === "sensor_msgs/msg/CompressedImage") {
      frames.push(stampNs(value.header.stamp).toString());
    }
    if (r.type === "foxglove_msgs/msg/ImageAnnotations") {
      for (const p of value.points) {
        annotations.push({ stamp: stampNs(p.timestamp).toString(), points: p.points.length, type: p.type });
      }
    }
  }
  await handle.close();
  console.log(JSON.stringify({
    messages: counts,
    statistics_messages: Number(reader.statistics?.messageCount ?? -1),
    encodings: [...encodings].sort(),
    frames,
    annotations,
  }));
}

main().catch((e) => {
  console.error(e);
  process.exit(1);
});
