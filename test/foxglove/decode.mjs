// Decode every message of hover_afsmc MCAP bags with Foxglove's own libraries.
// Usage: node decode.mjs FILE.mcap|BAG_DIR [...]   (run `npm ci` in this directory first)
// Prints one JSON line per file to stdout; on any failure one line per failing
// file to stderr ("file: topic: error") and exit code 1.
import { open, readdir, stat } from "node:fs/promises";
import { join } from "node:path";

let McapIndexedReader, zstd, parse, MessageReader;
try {
  ({ McapIndexedReader } = await import("@mcap/core"));
  zstd = (await import("@foxglove/wasm-zstd")).default;
  ({ parse } = await import("@foxglove/rosmsg"));
  ({ MessageReader } = await import("@foxglove/rosmsg2-serialization"));
  await zstd.isLoaded;
} catch (err) {
  console.error(`decode.mjs: cannot load the Foxglove libraries (run "npm ci" in test/foxglove): ${err.message}`);
  process.exit(1);
}

const decompressHandlers = {
  zstd: (buf, size) => zstd.decompress(buf, Number(size)),
  lz4: () => {
    throw new Error("lz4-compressed chunks are not supported by decode.mjs");
  },
};

// BigInt -> string, typed arrays -> plain arrays, NaN/Infinity -> string.
function toPlain(v) {
  if (typeof v === "bigint") return v.toString();
  if (typeof v === "number" && !Number.isFinite(v)) return String(v);
  if (ArrayBuffer.isView(v)) return Array.from(v, toPlain);
  if (Array.isArray(v)) return v.map(toPlain);
  if (v !== null && typeof v === "object") {
    return Object.fromEntries(Object.entries(v).map(([k, x]) => [k, toPlain(x)]));
  }
  return v;
}

class Failure extends Error {
  constructor(topic, message) {
    super(message);
    this.topic = topic;
  }
}

async function resolveMcap(arg) {
  if (!(await stat(arg)).isDirectory()) return arg;
  const found = (await readdir(arg)).filter((n) => n.endsWith(".mcap"));
  if (found.length !== 1) {
    throw new Error(`bag directory must hold exactly one *.mcap file, found ${found.length}`);
  }
  return join(arg, found[0]);
}

async function decodeFile(path) {
  const fh = await open(path, "r");
  try {
    const readable = {
      size: async () => BigInt((await fh.stat()).size),
      read: async (offset, size) => {
        const buf = Buffer.alloc(Number(size));
        const { bytesRead } = await fh.read(buf, 0, buf.length, Number(offset));
        if (bytesRead !== buf.length) throw new Error(`short read at offset ${offset}`);
        return buf;
      },
    };
    const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });

    const topics = {};
    const readers = new Map(); // channel id -> MessageReader
    for (const [id, ch] of reader.channelsById) {
      const schema = reader.schemasById.get(ch.schemaId);
      try {
        if (schema == undefined) throw new Error(`channel ${id} has no schema (schemaId ${ch.schemaId})`);
        if (schema.encoding !== "ros2msg") throw new Error(`schema encoding "${schema.encoding}" is not ros2msg`);
        if (ch.messageEncoding !== "cdr") throw new Error(`message encoding "${ch.messageEncoding}" is not cdr`);
        const text = new TextDecoder("utf-8", { fatal: true }).decode(schema.data);
        readers.set(id, new MessageReader(parse(text, { ros2: true })));
      } catch (err) {
        throw new Failure(ch.topic, `schema ${schema?.name ?? "?"}: ${err.message}`);
      }
      topics[ch.topic] ??= { type: schema.name, count: 0, first: null };
    }

    let total = 0;
    let last = "(no message read yet)"; // topic of the last message read, for chunk-level errors
    try {
      for await (const msg of reader.readMessages({ validateCrcs: true })) {
        const topic = reader.channelsById.get(msg.channelId)?.topic;
        const mr = readers.get(msg.channelId);
        if (mr == undefined) throw new Failure(last, `message on unknown channel ${msg.channelId}`);
        last = topic;
        let decoded;
        try {
          decoded = mr.readMessage(msg.data); // throws on any malformed message
        } catch (err) {
          throw new Failure(topic, `message #${topics[topic].count + 1} (log time ${msg.logTime}): ${err.message}`);
        }
        const entry = topics[topic];
        if (entry.count === 0) entry.first = toPlain(decoded);
        entry.count++;
        total++;
      }
    } catch (err) {
      throw err instanceof Failure ? err : new Failure(last, `reading after ${total} decoded messages: ${err.message}`);
    }

    // The index must have led us to every message the bag's Statistics record counts.
    const stats = reader.statistics;
    if (stats != undefined) {
      for (const [id, n] of stats.channelMessageCounts) {
        const t = reader.channelsById.get(id)?.topic ?? `(channel ${id})`;
        const got = topics[t]?.count ?? 0;
        if (BigInt(got) !== n) throw new Failure(t, `Statistics counts ${n} messages, indexed reader decoded ${got}`);
      }
    }
    return { file: path, topics, messages: total };
  } finally {
    await fh.close();
  }
}

const args = process.argv.slice(2);
if (args.length === 0) {
  console.error("usage: node decode.mjs FILE.mcap|BAG_DIR [...]");
  process.exit(2);
}
let ok = true;
for (const arg of args) {
  let path = arg;
  try {
    path = await resolveMcap(arg);
    console.log(JSON.stringify(await decodeFile(path)));
  } catch (err) {
    ok = false;
    const topic = err instanceof Failure ? err.topic : "(file)";
    console.error(`${path}: ${topic}: ${String(err?.message ?? err).replace(/\s+/g, " ")}`);
  }
}
process.exit(ok ? 0 : 1);
