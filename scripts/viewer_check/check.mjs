// The suite in a real viewer: Foxglove Studio 1.48 (web) in headless Chromium.
//
//   node --experimental-websocket check.mjs --cache DIR --layout FILE --out DIR
//        [--ws ws://127.0.0.1:PORT --sim-time-s 60] [--bag FILE.mcap]
//
// Serves the host page, Studio's bundle and React 17 (from DIR, installed by
// scripts/viewer-check.sh) on loopback, imports the layout through Studio's own
// "Import layout" action (the OS file dialog is replaced by a stub handing over the file),
// then
//   live (--ws): connects Studio to the bridge, waits until the bridge's time (its
//     Time broadcasts) reaches --sim-time-s, and checks the panels;
//   bag (--bag): opens the recorded MCAP through "Open local file" (the MCAP data source),
//     plays a few seconds and checks the same panels.
// Checks: the 3D panel shows the robot (pixels of the links' blue); every plot panel drew
// series (pixels of series colours beyond what the empty panel had). Screenshots go to
// --out; a JSON report to --out/report.json. Exit 0 when every check passed, 1 otherwise.

import { createServer } from "node:http";
import { mkdtempSync, readFileSync, writeFileSync, mkdirSync, statSync, rmSync } from "node:fs";
import { tmpdir, loadavg } from "node:os";
import { join, extname, resolve, basename } from "node:path";
import { createRequire } from "node:module";

const args = Object.fromEntries(process.argv.slice(2).reduce((acc, a, i, all) => {
  if (a.startsWith("--")) acc.push([a.slice(2), all[i + 1]?.startsWith("--") ? "1" : all[i + 1]]);
  return acc;
}, []));
const cache = resolve(args.cache);
const out = resolve(args.out);
mkdirSync(out, { recursive: true });
const require = createRequire(join(cache, "node_modules", "x.js"));
const { chromium } = require("playwright-core");

const HOST_PAGE = resolve(new URL(".", import.meta.url).pathname, "host.html");
const ROUTES = [
  ["/assets/", join(cache, "studio", "package", "assets")],
  ["/react/", join(cache, "react", "package", "umd")],
];
const FILES = {};  // served under /files/<name>
for (const key of ["layout", "bag"]) {
  if (args[key]) FILES[basename(args[key])] = resolve(args[key]);
}
const TYPES = { ".js": "text/javascript", ".html": "text/html", ".json": "application/json",
  ".wasm": "application/wasm", ".css": "text/css", ".png": "image/png", ".svg": "image/svg+xml",
  ".woff2": "font/woff2", ".ttf": "font/ttf" };

function serve() {
  const server = createServer((req, res) => {
    const url = new URL(req.url, "http://x");
    let file = null;
    if (url.pathname === "/") file = HOST_PAGE;
    else if (url.pathname.startsWith("/files/")) file = FILES[decodeURIComponent(url.pathname.slice(7))];
    else {
      for (const [prefix, dir] of ROUTES) {
        if (url.pathname.startsWith(prefix)) {
          const rel = decodeURIComponent(url.pathname.slice(prefix.length));
          if (!rel.includes("..")) file = join(dir, rel);
        }
      }
    }
    try {
      if (!file || !statSync(file).isFile()) throw new Error("no file");
      res.writeHead(200, { "content-type": TYPES[extname(file)] || "application/octet-stream" });
      res.end(readFileSync(file));
    } catch {
      res.writeHead(404);
      res.end();
    }
  });
  return new Promise((ok) => server.listen(0, "127.0.0.1", () => ok(server)));
}

const report = { checks: [], screenshots: [], load_average_1min: loadavg()[0] };
function check(name, ok, detail) {
  report.checks.push({ name, ok: Boolean(ok), detail });
  console.log(`${ok ? "PASS" : "FAIL"} ${name}: ${JSON.stringify(detail)}`);
}

const sleep = (ms) => new Promise((ok) => setTimeout(ok, ms));

async function shot(page, name, locator) {
  const path = join(out, `${name}.png`);
  const buf = await (locator ?? page).screenshot({ path });
  report.screenshots.push(path);
  return buf;
}

// Pixel counts of a PNG (decoded in a blank page's canvas): robot blue, series colours.
async function pixelCounts(helper, png) {
  return helper.evaluate(async (b64) => {
    const img = new Image();
    img.src = "data:image/png;base64," + b64;
    await img.decode();
    const c = document.createElement("canvas");
    c.width = img.width; c.height = img.height;
    const g = c.getContext("2d");
    g.drawImage(img, 0, 0);
    const d = g.getImageData(0, 0, c.width, c.height).data;
    let blue = 0, colourful = 0;
    for (let i = 0; i < d.length; i += 4) {
      const r = d[i], gr = d[i + 1], b = d[i + 2];
      // the links' blue (0.2, 0.4, 0.9) and its shades; not the grey grid or the goal line
      if (b > 120 && b > r + 70 && b > gr + 40) blue++;
      const mx = Math.max(r, gr, b), mn = Math.min(r, gr, b);
      if (mx - mn > 80) colourful++;
    }
    return { blue, colourful, pixels: d.length / 4 };
  }, png.toString("base64"));
}

async function bridgeTime(wsUrl, untilS, timeoutS) {
  // the bridge's Time broadcasts (binary op 0x02, uint64 ns): its latest /clock
  return new Promise((ok, fail) => {
    const ws = new WebSocket(wsUrl, ["foxglove.websocket.v1"]);
    ws.binaryType = "arraybuffer";
    let latest = 0;
    const timer = setTimeout(() => { ws.close(); fail(new Error(
      `sim time ${latest.toFixed(1)} s after ${timeoutS} s, wanted ${untilS} s`)); }, timeoutS * 1000);
    ws.onmessage = (ev) => {
      if (typeof ev.data === "string") return;
      const v = new DataView(ev.data);
      if (v.getUint8(0) !== 0x02) return;
      latest = Number(v.getBigUint64(1, true)) / 1e9;
      if (latest >= untilS) { clearTimeout(timer); ws.close(); ok(latest); }
    };
    ws.onerror = () => {};
  });
}

async function clickByLabel(page, labels, timeoutMs = 10000) {
  const deadline = Date.now() + timeoutMs;
  while (Date.now() < deadline) {
    for (const label of labels) {
      const loc = page.locator(`[aria-label="${label}"], [title="${label}"]`).first();
      if (await loc.count() && await loc.isVisible()) { await loc.click(); return label; }
      const text = page.getByText(label, { exact: true }).first();
      if (await text.count() && await text.isVisible()) { await text.click(); return label; }
    }
    await sleep(250);
  }
  throw new Error(`none of ${JSON.stringify(labels)} to click`);
}

async function importLayout(page, file) {
  await page.evaluate((name) => { window.__vcNextFile = "/files/" + name; }, basename(file));
  // the Layouts sidebar, then its "Import layout" action (the start dialog closed first)
  await page.keyboard.press("Escape");
  await sleep(500);
  await clickByLabel(page, ["Layouts", "Layout"]);
  await sleep(500);
  await clickByLabel(page, ["Import layout", "Import from file…"]);
  await page.waitForFunction(() => window.__vcNextFile === null, null, { timeout: 15000 });
}

const PICKER_STUB = () => {
  // window.showOpenFilePicker without the OS dialog: hands over the file set in
  // window.__vcNextFile (fetched from the check's server), as a FileSystemFileHandle would.
  window.__vcNextFile = null;
  window.showOpenFilePicker = async () => {
    const url = window.__vcNextFile;
    if (!url) throw new DOMException("no file", "AbortError");
    const blob = await (await fetch(url)).blob();
    const file = new File([blob], url.split("/").pop(), { lastModified: Date.now() });
    window.__vcNextFile = null;
    return [{ kind: "file", name: file.name, getFile: async () => file,
      queryPermission: async () => "granted", requestPermission: async () => "granted" }];
  };
};

const PLOTS = ["Plot!head_trace", "Plot!sigma2", "Plot!norms", "Plot!joints"];

async function checkPanels(page, helper, phase, baseline) {
  const counts = {};
  const scene = page.locator('[data-testid="panel-mouseenter-container 3D!snake"]');
  const s = await pixelCounts(helper, await shot(page, `${phase}-3d`, scene));
  counts["3D!snake"] = s;
  check(`${phase}: the 3D panel shows the robot (links' blue pixels)`, s.blue > 200, s);
  for (const id of PLOTS) {
    const loc = page.locator(`[data-testid="panel-mouseenter-container ${id}"]`);
    const c = await pixelCounts(helper, await shot(page, `${phase}-${id.replace("!", "-")}`, loc));
    counts[id] = c;
    const empty = baseline?.[id]?.colourful ?? 0;
    check(`${phase}: ${id} has data (series pixels beyond the empty panel's)`,
      c.colourful > empty + 150, { colourful: c.colourful, empty });
  }
  return counts;
}

async function main() {
  const server = await serve();
  const base = `http://127.0.0.1:${server.address().port}`;
  const profile = mkdtempSync(join(tmpdir(), "viewer-check-chromium-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: args.chromium || "/usr/bin/chromium",
    headless: true,
    viewport: { width: 1600, height: 1000 },
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync",
      "--enable-unsafe-swiftshader", "--use-angle=swiftshader"],
  });
  const errors = [];
  try {
    await context.addInitScript(PICKER_STUB);
    const helper = await context.newPage();
    const page = await context.newPage();
    page.on("pageerror", (e) => errors.push(String(e)));
    // 1. the app with no data: import the shipped layout, note the empty panels
    await page.goto(base + "/");
    await page.waitForTimeout(8000);
    await shot(page, "0-start");
    if (args.explore) {
      const labels = await page.$$eval("[aria-label], [title], button",
        (els) => els.map((e) => e.getAttribute("aria-label") || e.getAttribute("title") || e.textContent).filter(Boolean));
      console.log(JSON.stringify(labels));
    }
    await importLayout(page, args.layout);
    await page.waitForTimeout(3000);
    await shot(page, "1-layout-imported");
    let baseline = {};
    for (const id of ["3D!snake", ...PLOTS]) {
      const loc = page.locator(`[data-testid="panel-mouseenter-container ${id}"]`);
      check(`layout: panel ${id} is there`, await loc.count() === 1, {});
      if (await loc.count()) baseline[id] = await pixelCounts(helper, await loc.screenshot());
    }
    report.baseline = baseline;
    if (args.ws) {
      // 2. live
      await page.goto(`${base}/?ds=foxglove-websocket&ds.url=${encodeURIComponent(args.ws)}`);
      const t = await bridgeTime(args.ws, Number(args["sim-time-s"] || 60), 300);
      await page.waitForTimeout(2000);
      report.live_sim_time_s = t;
      await shot(page, "2-live");
      report.live = await checkPanels(page, helper, "live", baseline);
    }
    if (args.bag) {
      // 3. the bag, through Open local file (MCAP data source)
      await page.goto(base + "/");
      await page.waitForTimeout(6000);
      await page.evaluate((name) => { window.__vcNextFile = "/files/" + name; }, basename(args.bag));
      await clickByLabel(page, ["Open local file", "Open local file…"]);
      await page.waitForTimeout(6000);
      await clickByLabel(page, ["Play"]);
      await page.waitForTimeout(Number(args["bag-play-s"] || 8) * 1000);
      await clickByLabel(page, ["Pause"]);
      await page.waitForTimeout(2000);
      await shot(page, "3-bag");
      report.bag = await checkPanels(page, helper, "bag", baseline);
    }
  } catch (err) {
    check("the check ran to its end", false, String(err && err.stack || err));
    try { await shot(context.pages().at(-1), "error"); } catch {}
  } finally {
    report.page_errors = errors.slice(0, 20);
    writeFileSync(join(out, "report.json"), JSON.stringify(report, null, 2));
    await context.close();
    server.close();
    rmSync(profile, { recursive: true, force: true });  // the fresh Chromium profile
  }
  const failed = report.checks.filter((c) => !c.ok).length;
  console.log(`${report.checks.length - failed} of ${report.checks.length} checks passed; ` +
    `screenshots in ${out}`);
  process.exit(failed ? 1 : 0);
}

main();
