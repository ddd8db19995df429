// Reads an MCAP file with the TypeScript implementation and prints a JSON summary on stdout:
// message count per topic, schema name and encoding per topic, first/last log time, CRCs checked.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";

const handle = await open(process.argv[2], "r");
const reader = await McapIndexedReader.Initialize({
  readable: new FileHandleReadable(handle),
  decompressHandlers: await loadDecompressHandlers(),
});
const topics = {};
for (const channel of reader.channelsById.values()) {
  const schema = reader.schemasById.get(channel.schemaId);
  topics[channel.topic] = { count: 0, encoding: channel.messageEncoding, schema: schema ? schema.name : "" };
}
let first = null;
let last = null;
let bytes = 0;
for await (const message of reader.readMessages({ validateCrcs: true })) {
  const channel = reader.channelsById.get(message.channelId);
  topics[channel.topic].count += 1;
  bytes += message.data.byteLength;
  if (first === null || message.logTime < first) first = message.logTime;
  if (last === null || message.logTime > last) last = message.logTime;
}
await handle.close();
console.log(JSON.stringify({
  profile: reader.header.profile,
  topics,
  bytes,
  first_log_time: first === null ? null : first.toString(),
  last_log_time: last === null ? null : last.toString(),
}));
