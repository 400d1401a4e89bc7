#!/usr/bin/env node
// Watch an auv-cosim live view with Foxglove's own protocol client (@foxglove/ws-protocol
// FoxgloveClient over the `ws` WebSocket): subscribe to every advertised channel, decode
// every message with protobufjs from the advertised schema (a base64 FileDescriptorSet),
// and report what arrived until the server closes the connection (or SECONDS pass).
//
// Every message is also stamped as Lichtblick stamps it (its receive time is the last server
// time received before it): `lagging` counts the signal messages (auv_cosim.* schemas) whose
// stamp is not their own log time.
//
// Usage: node live_client.mjs ws://127.0.0.1:PORT [SECONDS] [SUBPROTOCOL,...]
//   -> one JSON object on stdout. Without SUBPROTOCOLs it offers both names of the protocol.
import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const NS = 1_000_000_000n;
const [url, seconds = "30", offered] = process.argv.slice(2);

const report = {
  serverName: null,
  subprotocol: null,
  capabilities: [],
  channels: {}, // topic -> {schemaName, encoding, schemaEncoding}
  counts: {},
  timesOk: true,
  badTimes: 0,
  decodeErrors: 0,
  state: [], // [logTime (string ns), x, y, z] of the first /auv/state messages
  serverTimes: 0,
  signalMessages: 0,
  lagging: 0,
  closed: false,
};
let lastTime; // the last server time received (bigint ns)

const bySubscription = new Map();
let client;
let ws;

// connect, retrying until the server listens; the handlers are attached before the
// connection opens, so that the serverInfo and advertise sent right away are seen
await new Promise((resolve, reject) => {
  const deadline = Date.now() + 20_000;
  const attempt = () => {
    // foxglove-sdk servers speak the protocol as "foxglove.sdk.v1"; older ones as
    // FoxgloveClient.SUPPORTED_SUBPROTOCOL ("foxglove.websocket.v1")
    const protocols = offered
      ? offered.split(",")
      : ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL];
    ws = new WebSocket(url, protocols);
    client = new FoxgloveClient({ ws });
    let opened = false;
    client.on("open", () => {
      opened = true;
      report.subprotocol = ws.protocol;
      resolve();
    });
    client.on("error", (err) => {
      if (opened) return;
      if (Date.now() > deadline) reject(err);
      else setTimeout(attempt, 50);
    });
    attachHandlers(client);
  };
  attempt();
});

function attachHandlers(client) {
  client.on("serverInfo", (info) => {
    report.serverName = info.name;
    report.capabilities = info.capabilities;
  });
  client.on("advertise", (channels) => {
    for (const ch of channels) {
      report.channels[ch.topic] = {
        schemaName: ch.schemaName,
        encoding: ch.encoding,
        schemaEncoding: ch.schemaEncoding,
      };
      const set = protobuf.descriptor.FileDescriptorSet.decode(Buffer.from(ch.schema, "base64"));
      const type = protobuf.Root.fromDescriptor(set, { keepCase: true }).lookupType(ch.schemaName);
      const signal = ch.schemaName.startsWith("auv_cosim.");
      bySubscription.set(client.subscribe(ch.id), { topic: ch.topic, type, signal });
    }
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const sub = bySubscription.get(subscriptionId);
    if (!sub) return;
    report.counts[sub.topic] = (report.counts[sub.topic] ?? 0) + 1;
    if (sub.signal) {
      report.signalMessages += 1;
      if (lastTime !== timestamp) report.lagging += 1;
    }
    let msg;
    try {
      msg = sub.type.decode(new Uint8Array(data.buffer, data.byteOffset, data.byteLength));
    } catch {
      report.decodeErrors += 1;
      return;
    }
    const holder = sub.topic === "/auv/hull" ? msg.entities[0] : msg;
    const ts = holder?.timestamp;
    const stamp = ts ? BigInt(String(ts.seconds ?? 0)) * NS + BigInt(ts.nanos ?? 0) : undefined;
    if (stamp !== timestamp) {
      report.timesOk = false;
      report.badTimes += 1;
    }
    if (sub.topic === "/auv/state" && report.state.length < 50) {
      report.state.push([timestamp.toString(), msg.x, msg.y, msg.z]);
    }
  });
  client.on("time", ({ timestamp }) => {
    report.serverTimes += 1;
    lastTime = timestamp;
  });
}

await new Promise((resolve) => {
  const timer = setTimeout(resolve, Number(seconds) * 1000);
  client.on("close", () => {
    report.closed = true;
    clearTimeout(timer);
    resolve();
  });
});
client.close();
process.stdout.write(JSON.stringify(report) + "\n");
