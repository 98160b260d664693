// Foxglove's own WebSocket client against hover_afsmc's live view.
// Usage (run `npm ci` in this directory first):
//   node live.mjs check PORT NS [STATES]   connect as the Foxglove app does (foxglove.sdk.v1),
//       subscribe to NS/state and NS/fault_status, decode with rosmsg2-serialization,
//       inject a fault, see it in fault_status, send a malformed and a refused call,
//       clear the faults; prints one JSON document, exit code 1 on any failure.
//   node live.mjs watch PORT SECONDS [stall]   subscribe to every channel and decode every
//       message (stall: subscribe, then never read again); prints one JSON line.
import { parse } from "@foxglove/rosmsg";
import { MessageReader, MessageWriter } from "@foxglove/rosmsg2-serialization";
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const SUBPROTOCOL = "foxglove.sdk.v1";
const [mode, port, ...rest] = process.argv.slice(2);
const url = `ws://127.0.0.1:${port}`;

// BigInt -> number, typed arrays -> plain arrays (JSON).
function toPlain(v) {
  if (typeof v === "bigint") return Number(v);
  if (ArrayBuffer.isView(v)) return Array.from(v, toPlain);
  if (Array.isArray(v)) return v.map(toPlain);
  if (v !== null && typeof v === "object") {
    return Object.fromEntries(Object.entries(v).map(([k, x]) => [k, toPlain(x)]));
  }
  return v;
}

const bytes = (view) => new Uint8Array(view.buffer, view.byteOffset, view.byteLength);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

function fail(message) {
  console.error(`live.mjs: ${message}`);
  process.exit(1);
}

// A client on a socket that asks for `protocol`; resolves once the server's channels and
// services are known.
function connect(protocol) {
  const ws = new WebSocket(url, [protocol]);
  const client = new FoxgloveClient({ ws });
  const state = { ws, client, channels: new Map(), services: new Map(), times: [], info: null };
  return new Promise((resolve, reject) => {
    client.on("error", (err) => reject(err));
    client.on("serverInfo", (info) => (state.info = info));
    client.on("time", (t) => state.times.push(Number(t.timestamp)));
    client.on("advertise", (chs) => {
      for (const ch of chs) state.channels.set(ch.topic, ch);
      if (state.services.size > 0) resolve(state);
    });
    client.on("advertiseServices", (svcs) => {
      for (const s of svcs) state.services.set(s.name, s);
      if (state.channels.size > 0) resolve(state);
    });
  });
}

// Connect once the server listens (it may still be starting): retry for up to `ms`.
async function connectWithin(ms) {
  const end = Date.now() + ms;
  for (;;) {
    try {
      return await Promise.race([connect(SUBPROTOCOL), sleep(10000).then(() => null)]);
    } catch (err) {
      if (Date.now() > end) fail(`cannot connect to ${url}: ${err.message}`);
      await sleep(500);
    }
  }
}

// The old subprotocol is refused: the SDK's server speaks only foxglove.sdk.v1.
async function oldProtocolRefusal() {
  try {
    await Promise.race([connect("foxglove.websocket.v1"), sleep(5000)]);
    return "accepted";
  } catch (err) {
    return err.message;
  }
}

async function check(ns, wantStates) {
  const conn = await connectWithin(60000);
  const refusal = await oldProtocolRefusal();
  if (conn == null) fail(`no channels and services from ${url}`);
  const { client, channels, services } = conn;
  const readers = new Map();
  const received = { state: [], fault_status: [] };
  const bySubscription = new Map();
  for (const name of ["state", "fault_status"]) {
    const ch = channels.get(`${ns}/${name}`);
    if (ch == undefined) fail(`no channel ${ns}/${name}`);
    readers.set(ch.id, new MessageReader(parse(ch.schema, { ros2: true })));
    bySubscription.set(client.subscribe(ch.id), { ch, name });
  }
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const { ch, name } = bySubscription.get(subscriptionId);
    const msg = toPlain(readers.get(ch.id).readMessage(bytes(data)));
    received[name].push({ log_time: Number(timestamp), msg });
  });

  // Service calls: CDR requests written against the advertised request schema.
  let nextCall = 1;
  const pending = new Map();
  client.on("serviceCallResponse", (r) => pending.get(r.callId)?.({ response: r }));
  client.on("serviceCallFailure", (f) => pending.get(f.callId)?.({ failure: f.message }));
  function call(name, payload) {
    const svc = services.get(name);
    if (svc == undefined) fail(`no service ${name}`);
    const callId = nextCall++;
    const reply = new Promise((resolve) => pending.set(callId, resolve));
    client.sendServiceCallRequest({ serviceId: svc.id, callId, encoding: "cdr", data: payload });
    return Promise.race([reply, sleep(20000).then(() => ({ failure: "no answer in 20 s" }))]);
  }
  function encode(name, request) {
    const svc = services.get(name);
    return new MessageWriter(parse(svc.request.schema, { ros2: true })).writeMessage(request);
  }
  function decode(name, reply) {
    if (reply.response == undefined) return { failure: reply.failure };
    const svc = services.get(name);
    const reader = new MessageReader(parse(svc.response.schema, { ros2: true }));
    return toPlain(reader.readMessage(bytes(reply.response.data)));
  }
  async function waitFor(predicate, ms) {
    const end = Date.now() + ms;
    while (Date.now() < end) {
      if (predicate()) return true;
      await sleep(50);
    }
    return predicate();
  }

  if (!(await waitFor(() => received.state.length >= wantStates, 60000))) {
    fail(`only ${received.state.length} state messages in 60 s`);
  }
  const inject = `${ns}/plant_sim/inject_fault`;
  const param = (name, value) => ({ name, value });
  const loe = encode(inject, {
    parameters: [
      param("actuator", { type: 2, integer_value: 2n }),
      param("mode", { type: 4, string_value: "loss_of_effectiveness" }),
      param("effectiveness", { type: 3, double_value: 0.5 }),
    ],
  });
  const injected = decode(inject, await call(inject, loe));
  const u2 = (m) => m.status.find((s) => s.name.startsWith("plant_sim: actuator u2"));
  const seen = await waitFor(
    () => received.fault_status.some((r) => u2(r.msg)?.values[0].value === "loss_of_effectiveness"),
    20000,
  );
  const faultSeen = received.fault_status.find(
    (r) => u2(r.msg)?.values[0].value === "loss_of_effectiveness",
  );
  const malformed = decode(inject, await call(inject, new Uint8Array([0, 1, 0, 0, 255, 255, 255, 127, 1])));
  const statesAtMalformed = received.state.length;
  const refused = decode(inject, await call(inject, encode(inject, {
    parameters: [param("actuator", { type: 2, integer_value: 9n }),
      param("mode", { type: 4, string_value: "none" })],
  })));
  const clear = `${ns}/plant_sim/clear_faults`;
  const cleared = decode(clear, await call(clear, encode(clear, {})));
  const goesOn = await waitFor(() => received.state.length >= statesAtMalformed + 5, 20000);
  client.close();
  const out = {
    old_protocol: refusal,
    protocol: conn.ws.protocol,
    capabilities: conn.info?.capabilities ?? [],
    channels: [...channels.values()].map((c) => ({
      topic: c.topic, encoding: c.encoding, schemaName: c.schemaName,
      schemaEncoding: c.schemaEncoding, schema: c.schema })),
    services: [...services.values()].map((s) => ({ name: s.name, type: s.type,
      request: s.request?.schemaName, response: s.response?.schemaName })),
    states: received.state,
    times: conn.times,
    injected,
    fault_seen: seen ? faultSeen : null,
    malformed,
    refused,
    cleared,
    states_after_malformed: received.state.length - statesAtMalformed,
    loop_went_on: goesOn,
  };
  console.log(JSON.stringify(out));
}

async function watch(seconds, stall) {
  const conn = await connectWithin(60000);
  if (conn == null) fail(`no channels from ${url}`);
  const { client, channels, ws } = conn;
  const readers = new Map();
  const byId = new Map();
  const perTopic = {};
  for (const ch of channels.values()) {
    const id = client.subscribe(ch.id);
    readers.set(id, new MessageReader(parse(ch.schema, { ros2: true })));
    byId.set(id, ch.topic);
  }
  let messages = 0;
  let decodeErrors = 0;
  let stalled = false;
  client.on("message", ({ subscriptionId, data }) => {
    messages++;
    const topic = byId.get(subscriptionId);
    perTopic[topic] = (perTopic[topic] ?? 0) + 1;
    try {
      readers.get(subscriptionId).readMessage(bytes(data));
    } catch {
      decodeErrors++;
    }
    // A stalled viewer: it takes a first message, then never reads from its socket.
    if (stall && !stalled) {
      stalled = true;
      ws._socket.pause();
    }
  });
  let closed = null;
  client.on("close", (e) => (closed = e.code));
  const started = Date.now();
  const report = () => {
    const elapsed = (Date.now() - started) / 1000;
    console.log(JSON.stringify({ messages, decode_errors: decodeErrors, stalled, closed,
      rate: messages / elapsed, topics: perTopic }));
    process.exit(0);
  };
  // Stopped early (a benchmark's run ended): report what came so far.
  process.on("SIGTERM", report);
  await sleep(seconds * 1000);
  report();
}

if (mode === "check") {
  await check(rest[0], Number(rest[1] ?? 20));
  process.exit(0);
} else if (mode === "watch") {
  await watch(Number(rest[0]), rest[1] === "stall");
} else {
  fail("usage: node live.mjs check PORT NS [STATES] | watch PORT SECONDS [stall]");
}
