#!/usr/bin/env node
// Read an auv-cosim MCAP recording with the TypeScript reference reader (@mcap/core):
// once with the indexed reader (summary section, chunk indexes) and once with the stream
// reader (record by record), both validating CRCs. Every message is decoded with
// protobufjs from the FileDescriptorSet stored as its channel's schema.
//
// Usage: node read_mcap.mjs FILE.mcap   -> prints one JSON object on stdout.
import { open, readFile } from "node:fs/promises";

import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import protobuf from "protobufjs";
import "protobufjs/ext/descriptor/index.js";

const NS = 1_000_000_000n;

function messageTypes() {
  const cache = new Map();
  return (schema) => {
    let type = cache.get(schema.id);
    if (!type) {
      if (schema.encoding !== "protobuf") throw new Error(`schema ${schema.name}: encoding ${schema.encoding}`);
      const set = protobuf.descriptor.FileDescriptorSet.decode(schema.data);
      const root = protobuf.Root.fromDescriptor(set, { keepCase: true });
      type = root.lookupType(schema.name);
      cache.set(schema.id, type);
    }
    return type;
  };
}

function stampOf(topic, msg) {
  const holder = topic === "/auv/hull" ? msg.entities[0] : msg;
  const ts = holder.timestamp;
  if (!ts) return undefined;
  return BigInt(String(ts.seconds ?? 0)) * NS + BigInt(ts.nanos ?? 0);
}

function newTally() {
  return { counts: {}, schemas: {}, messages: 0, timesOk: true, badTimes: 0, nonFinite: 0 };
}

function tallyMessage(tally, typeOf, channel, schema, message) {
  const type = typeOf(schema);
  const msg = type.decode(message.data);
  tally.counts[channel.topic] = (tally.counts[channel.topic] ?? 0) + 1;
  tally.schemas[channel.topic] = schema.name;
  tally.messages += 1;
  const ts = stampOf(channel.topic, msg);
  if (!(message.logTime === message.publishTime && message.logTime === ts)) {
    tally.timesOk = false;
    tally.badTimes += 1;
  }
  if (channel.metadata.has("auv_cosim.fields")) {
    for (const field of type.fieldsArray) {
      const v = msg[field.name];
      if (typeof v === "number" && !Number.isFinite(v)) tally.nonFinite += 1;
    }
  }
}

async function readIndexed(path, decompressHandlers) {
  const handle = await open(path, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers,
    });
    const typeOf = messageTypes();
    const tally = newTally();
    for await (const message of reader.readMessages({ validateCrcs: true })) {
      const channel = reader.channelsById.get(message.channelId);
      const schema = reader.schemasById.get(channel.schemaId);
      tallyMessage(tally, typeOf, channel, schema, message);
    }
    const metadata = [];
    for await (const m of reader.readMetadata()) metadata.push(m.name);
    const attachments = [];
    for await (const a of reader.readAttachments({ validateCrcs: true })) attachments.push(a.name);
    const statistics = {};
    for (const [id, n] of reader.statistics?.channelMessageCounts ?? []) {
      statistics[reader.channelsById.get(id).topic] = Number(n);
    }
    return {
      profile: reader.header.profile,
      library: reader.header.library,
      chunks: reader.chunkIndexes.length,
      statistics,
      metadata,
      attachments,
      ...tally,
    };
  } finally {
    await handle.close();
  }
}

function readStream(bytes, decompressHandlers) {
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(bytes);
  const schemas = new Map();
  const channels = new Map();
  const typeOf = messageTypes();
  const tally = newTally();
  const metadata = [];
  const attachments = [];
  let footer = false;
  for (let rec; (rec = reader.nextRecord()); ) {
    switch (rec.type) {
      case "Schema":
        schemas.set(rec.id, rec);
        break;
      case "Channel":
        channels.set(rec.id, rec);
        break;
      case "Message": {
        const channel = channels.get(rec.channelId);
        tallyMessage(tally, typeOf, channel, schemas.get(channel.schemaId), rec);
        break;
      }
      case "Metadata":
        metadata.push(rec.name);
        break;
      case "Attachment":
        attachments.push(rec.name);
        break;
      case "Footer":
        footer = true;
        break;
      default:
        break;
    }
  }
  return { done: reader.done(), footer, metadata, attachments, ...tally };
}

async function main() {
  const path = process.argv[2];
  if (!path) {
    console.error("usage: node read_mcap.mjs FILE.mcap");
    process.exit(2);
  }
  const decompressHandlers = await loadDecompressHandlers();
  const indexed = await readIndexed(path, decompressHandlers);
  const stream = readStream(new Uint8Array(await readFile(path)), decompressHandlers);
  process.stdout.write(`${JSON.stringify({ file: path, indexed, stream })}\n`);
}

main().catch((err) => {
  console.error(`read_mcap.mjs: ${err.stack ?? err}`);
  process.exit(1);
});
