// The official protocol client against the bridge: @foxglove/ws-protocol's FoxgloveClient,
// offering exactly one subprotocol.
//
//   node --experimental-websocket ws_client.mjs CACHE_DIR ws://127.0.0.1:PORT SUBPROTOCOL SECONDS
//
// Subscribes to every advertised channel for SECONDS and prints one JSON line: the negotiated
// subprotocol, the server's name and capabilities, its latest time and the messages received
// per topic. Exit 0 when the subprotocol was negotiated and /joint_states, /tf and /scene
// delivered messages; 1 otherwise.
import { createRequire } from "node:module";

const [cache, url, proto, seconds] = process.argv.slice(2);
const require = createRequire(cache + "/node_modules/x.js");
const { FoxgloveClient } = require("@foxglove/ws-protocol");

const ws = new WebSocket(url, [proto]);
const client = new FoxgloveClient({ ws });
const counts = {};
const subs = new Map();
let serverInfo = null;
let time = 0;
client.on("serverInfo", (info) => { serverInfo = info; });
client.on("time", (t) => { time = Number(t.timestamp) / 1e9; });
client.on("advertise", (channels) => {
  for (const ch of channels) {
    counts[ch.topic] = 0;
    subs.set(client.subscribe(ch.id), ch.topic);
  }
});
client.on("message", ({ subscriptionId }) => {
  const topic = subs.get(subscriptionId);
  if (topic) counts[topic]++;
});
client.on("error", (e) => console.error("ws-protocol client error:", e?.message ?? e));
setTimeout(() => {
  const ok = ws.protocol === proto && ["/joint_states", "/tf", "/scene"].every((t) => counts[t] > 0);
  console.log(JSON.stringify({ ok, offered: proto, negotiated: ws.protocol, server: serverInfo?.name,
    capabilities: serverInfo?.capabilities, server_time_s: time, per_topic: counts }));
  client.close();
  process.exit(ok ? 0 : 1);
}, Number(seconds) * 1000);
