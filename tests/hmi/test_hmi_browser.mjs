// The web HMI in a real browser: Debian's chromium driven by playwright-core, against the simulated
// line running in real time with its PLC server, records and HMI on loopback. Checks: the counters
// on the page equal the PLC map's (read over Modbus TCP by this script), a recipe switch from the
// page reaches the loop (the PLC map's active recipe and the records follow), a wrong token is
// refused and changes nothing, and every page renders (a screenshot of each is kept as an artifact).
//   node test_hmi_browser.mjs CELL_BINARY SOURCE_DIR ARTIFACT_DIR
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { createHash } from "node:crypto";
import fs from "node:fs";
import net from "node:net";
import os from "node:os";
import path from "node:path";

const [cellBin, sourceDir, artifacts] = process.argv.slice(2);
if (!cellBin || !sourceDir || !artifacts) throw new Error("usage: test_hmi_browser.mjs CELL SOURCE_DIR ARTIFACT_DIR");
// Both tools come from scripts/setup.sh: without them the test fails (it never skips).
const CHROMIUM = "/usr/bin/chromium";
if (!fs.existsSync(CHROMIUM)) throw new Error(`${CHROMIUM} missing: scripts/setup.sh installs Debian's chromium`);
let chromium;
try {
  ({ chromium } = await import("playwright-core"));
} catch (e) {
  throw new Error(`playwright-core missing (${e.code || e.message}): scripts/setup.sh installs it into tests/hmi/node_modules`);
}
fs.mkdirSync(artifacts, { recursive: true });

const work = fs.mkdtempSync(path.join(os.tmpdir(), "cell-hmi-"));
const salt = "test-salt-" + process.pid;
const operatorToken = "operator-" + Math.random().toString(36).slice(2);
const sha = (s) => createHash("sha256").update(s).digest("hex");
const deadline = Date.now() + 170_000;  // the whole test, bounded
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

let checks = 0;
const check = (what, fn) => { fn(); ++checks; console.log("ok: " + what); };

// The recipe library: the shipped one and gear20b, a copy of gear20 under another name and number,
// so the gears after the page's switch are still judged as parts (under can330 most would not be
// found at all, and whether any is would depend on timing).
const library = path.join(work, "recipes");
fs.cpSync(path.join(sourceDir, "recipes/products"), library, { recursive: true });
fs.cpSync(path.join(library, "gear20"), path.join(library, "gear20b"), { recursive: true });
const gear20b = path.join(library, "gear20b", "recipe.yaml");
const copied = fs.readFileSync(gear20b, "utf8");
assert.match(copied, /^name: "gear20"$/m);
assert.match(copied, /^number: 2$/m);
fs.writeFileSync(gear20b, copied.replace(/^name: "gear20"$/m, 'name: "gear20b"').replace(/^number: 2$/m, "number: 3"));

// Gears judged in real time at 200 mm/s (about 0.3 s apart: the run lasts about 45 s, so the switch
// falls in it even on loaded cores); the final state lingers for the checks.
const parts = 150;
fs.writeFileSync(path.join(work, "line.yaml"), `
line:
  name: browser-test
recipes:
  library: ${library}
plc:
  enabled: true
  port: 0
records:
  db: ${path.join(work, "records.db")}
hmi:
  enabled: true
  port: 0
  frame_interval_ms: 100
  token_salt: ${salt}
  operator_token_sha256: ${sha(salt + operatorToken)}
loop:
  clock: wall
  linger_s: 90
sim:
  products: [gear]
  parts: ${parts}
  speed_mm_s: 200
`);

// One Modbus TCP read of input registers (function 04), by this script's own framing.
function readInputRegisters(port, address, count) {
  return new Promise((resolve, reject) => {
    const s = net.connect(port, "127.0.0.1");
    const req = Buffer.from([0, 1, 0, 0, 0, 6, 1, 4, address >> 8, address & 255, count >> 8, count & 255]);
    let got = Buffer.alloc(0);
    s.setTimeout(3000, () => { s.destroy(); reject(new Error("modbus: no answer")); });
    s.on("connect", () => s.write(req));
    s.on("data", (d) => {
      got = Buffer.concat([got, d]);
      if (got.length >= 9 && got.length >= 9 + got[8]) {
        s.end();
        if (got[7] !== 4) return reject(new Error("modbus exception " + got[8]));
        const regs = [];
        for (let i = 0; i < count; ++i) regs.push(got.readUInt16BE(9 + 2 * i));
        resolve(regs);
      }
    });
    s.on("error", reject);
  });
}
const u32 = (regs, at) => regs[at] * 65536 + regs[at + 1];  // high word first (the map's default)

const cell = spawn(cellBin, ["run", "--line", path.join(work, "line.yaml")], { cwd: sourceDir, stdio: ["ignore", "ignore", "pipe"] });
let stderr = "";
cell.stderr.on("data", (d) => { stderr += d; });
const waitFor = async (what, fn, ms = 30000) => {
  const until = Math.min(Date.now() + ms, deadline);
  for (;;) {
    const v = await fn();
    if (v) return v;
    if (Date.now() > until) throw new Error("timed out waiting for " + what + "\n" + stderr);
    await sleep(100);
  }
};

let context;
try {
  const hmiPort = +(await waitFor("the HMI's port", () => (stderr.match(/serving on http:\/\/127\.0\.0\.1:(\d+)/) || [])[1]));
  const plcPort = +(await waitFor("the PLC's port", () => (stderr.match(/serving on 127\.0\.0\.1:(\d+)/) || [])[1]));
  const base = `http://127.0.0.1:${hmiPort}`;
  const api = async (p) => (await fetch(base + p)).json();

  context = await chromium.launchPersistentContext(fs.mkdtempSync(path.join(work, "profile-")), {
    executablePath: CHROMIUM,
    headless: true,
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--no-first-run"],
    viewport: { width: 1280, height: 900 },
  });
  const page = context.pages()[0] || (await context.newPage());
  // The page must need nothing beyond the cell.
  const outside = [];
  page.on("request", (r) => { if (!r.url().startsWith(base) && !r.url().startsWith("blob:") && !r.url().startsWith("data:")) outside.push(r.url()); });

  // Live view: pictures keep coming, with the parts drawn.
  await page.goto(base + "/live");
  await page.waitForFunction(() => window.cellLatencies && window.cellLatencies.length >= 4, null, { timeout: 20000 });
  await waitFor("parts judged", async () => (await api("/api/status")).counters?.parts >= 5);
  await sleep(600);
  await page.screenshot({ path: path.join(artifacts, "live.png") });
  check("the live view shows new pictures", () => assert.ok(true));

  // Recipes: a wrong token is refused and changes nothing.
  await page.goto(base + "/recipes");
  await page.waitForSelector('button[data-recipe="gear20b"]');
  await page.fill("#token", "not-the-token");
  const refused = page.waitForResponse((r) => r.url().endsWith("/api/recipes/switch"));
  await page.click('button[data-recipe="gear20b"]');
  const refusedStatus = (await refused).status();
  await page.waitForSelector("#result.refused");
  const refusedText = await page.textContent("#result");
  check("a wrong token is refused (403, said on the page)", () => {
    assert.equal(refusedStatus, 403);
    assert.match(refusedText, /refused/);
  });
  await sleep(300);
  const afterRefusal = await api("/api/status");
  check("the refused switch changed nothing", () => {
    assert.equal(afterRefusal.recipe, "gear20");
    assert.equal(afterRefusal.counters.recipe_switches, 0);
  });
  await page.screenshot({ path: path.join(artifacts, "recipes-refused.png") });

  // The operator's token: the switch reaches the loop.
  const before = await api("/api/status");
  await page.fill("#token", operatorToken);
  const accepted = page.waitForResponse((r) => r.url().endsWith("/api/recipes/switch"));
  await page.click('button[data-recipe="gear20b"]');
  assert.equal((await accepted).status(), 200);
  await page.waitForSelector("#result.done");
  const reply = await page.textContent("#result");
  assert.match(reply, /switched: gear20 \(2\) -> gear20b \(3\)/);
  const switchedAfter = +reply.match(/after part sequence (\d+)/)[1];
  const switched = await waitFor("the loop on gear20b", async () => { const s = await api("/api/status"); return s.recipe === "gear20b" && s; });
  // The PLC's snapshot is published at the loop's next cycle.
  const plcRecipe = await waitFor("the PLC map's active recipe", async () => (await readInputRegisters(plcPort, 9, 1))[0] === 3 && 3, 5000);
  check("the switch from the page reached the loop (status, PLC map)", () => {
    assert.equal(switched.counters.recipe_switches, 1);
    assert.equal(plcRecipe, 3);
  });
  check("the switch came mid-run", () => assert.ok(before.counters.parts < parts && switchedAfter > 0));
  await page.goto(base + "/recipes");
  await page.waitForSelector("#changes td");
  const changes = await page.textContent("#changes");
  check("the changes page names who switched and who was refused", () => {
    assert.match(changes, /operator \(127\.0\.0\.1\)/);
    assert.match(changes, /refused: no valid token/);
  });
  await page.screenshot({ path: path.join(artifacts, "recipes.png") });

  // The run ends; the cell lingers. The counters page equals the PLC map.
  await waitFor("the run's end", async () => (await api("/api/status")).running === false, 90000);
  await page.goto(base + "/counters");
  await page.waitForFunction(() => document.querySelector('[data-counter="parts"]').textContent !== "-");
  await sleep(1500);  // two status polls after the end
  const shown = await page.evaluate(() => {
    const v = {};
    for (const td of document.querySelectorAll("#live-counters [data-counter]")) v[td.dataset.counter] = +td.textContent;
    for (const td of document.querySelectorAll("#live-counters [data-reason]")) v[td.dataset.reason] = +td.textContent;
    return v;
  });
  const regs = await readInputRegisters(plcPort, 30, 22);
  const plc = { parts: u32(regs, 0), accepted: u32(regs, 2), rejected: u32(regs, 4), no_match: u32(regs, 6), low_score: u32(regs, 8),
                defect: u32(regs, 10), size: u32(regs, 12), not_inspected: u32(regs, 14), rejects_fired: u32(regs, 16),
                rejects_confirmed: u32(regs, 18) };
  // The records, not the simulator's count, say how many verdicts there were (a part the matcher
  // did not find is no verdict).
  const recorded = (await api("/api/counters?by=recipe")).rows.reduce((n, r) => n + r.parts, 0);
  check(`the page's counters equal the PLC map's (${JSON.stringify(plc)}) and the records' ${recorded}`, () => {
    for (const k of Object.keys(plc)) assert.equal(shown[k], plc[k], k);
    assert.ok(plc.parts > 0);
    assert.equal(plc.parts, recorded);
  });
  // Every verdict up to the switch is gear20's, every one after it gear20b's (the records say so).
  const all = (await api("/api/events?verdict=&limit=1000")).events;
  const afterSwitch = all.filter((e) => e.seq > switchedAfter).length;
  check(`the records carry gear20 up to part ${switchedAfter} and gear20b for the ${afterSwitch} after it`, () => {
    assert.ok(afterSwitch > 0, "parts judged after the switch");
    assert.equal(all.length, recorded);
    for (const e of all) assert.equal(e.recipe, e.seq <= switchedAfter ? "gear20" : "gear20b", "part " + e.seq);
  });
  await page.waitForSelector("#by-recipe td");
  const byRecipe = await page.textContent("#by-recipe");
  check("the counters by recipe show gear20's and gear20b's", () => {
    assert.match(byRecipe, /gear20/);
    assert.match(byRecipe, /gear20b/);
  });

  // The reject rate plot in 10 s buckets. When each part was judged depends on the scheduling, so
  // the reference is the test's own bucketing of the run's recorded events (read above, after the
  // run's end): the plot must show exactly those buckets, in time order, totalling the PLC's
  // counters, drawn higher for a higher rate, with the switch marked where gear20b's first part is.
  await page.selectOption("#bucket", "10");
  await page.waitForFunction(() => /per 10 s/.test(document.querySelector("#rate").textContent));
  const plot = await page.evaluate(() => ({
    points: [...document.querySelectorAll("#rate circle")].map((c) => ({
      start: +c.dataset.start, parts: +c.dataset.parts, rejected: +c.dataset.rejected, cy: +c.getAttribute("cy") })),
    marks: [...document.querySelectorAll("#rate line.mark")].map((l) => ({ recipe: l.dataset.recipe, start: +l.dataset.start })),
  }));
  const bucketOf = (t) => Math.floor(t / 10) * 10;  // as the records view buckets (floor of t / bucket)
  const expected = new Map();
  for (const e of all) {
    const b = expected.get(bucketOf(e.time_unix_s)) || { start: bucketOf(e.time_unix_s), parts: 0, rejected: 0 };
    b.parts += 1;
    b.rejected += e.verdict === "reject" ? 1 : 0;
    expected.set(b.start, b);
  }
  const firstNew = Math.min(...all.filter((e) => e.recipe === "gear20b").map((e) => e.time_unix_s));
  check(`the rate plot's ${plot.points.length} buckets are the run's, in time order, totalling the PLC's counters`, () => {
    const sum = (k) => plot.points.reduce((n, p) => n + p[k], 0);
    assert.equal(sum("parts"), plc.parts);
    assert.equal(sum("rejected"), plc.rejected);
    for (let i = 1; i < plot.points.length; ++i) assert.ok(plot.points[i].start > plot.points[i - 1].start, "bucket " + i);
    assert.deepEqual(plot.points.map(({ start, parts, rejected }) => ({ start, parts, rejected })),
                     [...expected.values()].sort((a, b) => a.start - b.start));
    const rate = (p) => p.rejected / p.parts;
    for (const p of plot.points)
      for (const q of plot.points) if (rate(p) > rate(q)) assert.ok(p.cy < q.cy, `${p.start} drawn above ${q.start}`);
  });
  check("the rate plot marks the one switch, to gear20b, in the bucket of gear20b's first part", () => {
    assert.deepEqual(plot.marks, [{ recipe: "gear20b", start: bucketOf(firstNew) }]);
  });
  await page.screenshot({ path: path.join(artifacts, "counters.png"), fullPage: true });

  // Rejects: the gallery shows the latest rejects' pictures; the search filters by reason.
  await page.goto(base + "/rejects");
  await page.waitForSelector("#events td");
  await page.waitForFunction(() => [...document.querySelectorAll("#gallery img")].some((i) => i.complete && i.naturalWidth > 0), null, { timeout: 10000 });
  await page.screenshot({ path: path.join(artifacts, "rejects.png"), fullPage: true });
  const reasons = (await api("/api/counters?by=reason")).rows.filter((r) => r.key !== "none" && r.rejected > 0);
  assert.ok(reasons.length > 0, "the run had rejects");
  const reason = reasons[0].key;
  await page.selectOption('select[name="reason"]', reason);
  await page.click('form button[type="submit"]');
  await page.waitForFunction((want) => {
    const rows = [...document.querySelectorAll("#events tr")].slice(1);
    return rows.length === want && rows.every((r) => r.children[4].textContent === document.querySelector('select[name="reason"]').value);
  }, reasons[0].rejected);
  const rows = await page.$$eval("#events tr", (t) => t.length - 1);
  check(`the search by reason lists exactly the ${reasons[0].rejected} ${reason} rejects`, () => assert.equal(rows, reasons[0].rejected));

  // /metrics agrees with the map.
  const metrics = await (await fetch(base + "/metrics")).text();
  check("/metrics counts the same parts", () => {
    assert.match(metrics, new RegExp(`^cell_parts_total ${plc.parts}$`, "m"));
    assert.match(metrics, /^cell_inspection_seconds_count \d+$/m);
    assert.match(metrics, /^# TYPE cell_reject_lateness_seconds histogram$/m);
  });
  check("no request left the cell", () => assert.deepEqual(outside, []));
  console.log(`${checks} passed, 0 failed`);
} finally {
  if (context) await context.close();
  cell.kill("SIGTERM");
  await new Promise((r) => cell.once("exit", r));
  fs.writeFileSync(path.join(artifacts, "cell-stderr.txt"), stderr);
  fs.rmSync(work, { recursive: true, force: true });
}
