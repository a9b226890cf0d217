// End to end: the real `hardline serve` on an ephemeral loopback port, the viewer it serves
// at `/`, in Debian's chromium driven by playwright-core. Frames arrive at the requested
// rate, a drag orbits and changes the image, the mask view shows a mask, and a lost server
// is shown. Usage: node tests/web/viewer.e2e.mjs PATH/TO/hardline
// Exits 77 (ctest: skipped) when chromium or playwright-core is missing (scripts/test.sh
// installs both). HARDLINE_E2E_SCREENSHOT=FILE saves a screenshot of the viewer.
import { spawn } from 'node:child_process';
import { existsSync, mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import assert from 'node:assert/strict';

const CHROMIUM = process.env.HARDLINE_CHROMIUM || '/usr/bin/chromium';
const hardline = process.argv[2] || path.resolve('build/bin/hardline');
const t0 = Date.now();
const log = (...a) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)}s]`, ...a);

if (!existsSync(CHROMIUM)) {
  console.log(`SKIP: ${CHROMIUM} is missing (apt-get install chromium; scripts/test.sh does)`);
  process.exit(77);
}
let chromium;
try {
  ({ chromium } = await import('playwright-core'));
} catch {
  console.log('SKIP: playwright-core is missing (npm ci --prefix tests/web; scripts/test.sh does)');
  process.exit(77);
}
if (!existsSync(hardline)) throw new Error(`no hardline binary at ${hardline}`);

const scratch = mkdtempSync(path.join(tmpdir(), 'hardline-e2e-'));
const scenesDir = path.join(scratch, 'scenes');
const profile = path.join(scratch, 'chromium');
let server = null;
let context = null;

function startServer() {
  return new Promise((resolve, reject) => {
    const { mkdirSync } = require_fs;
    mkdirSync(scenesDir, { recursive: true });
    const p = spawn(hardline, ['serve', '--listen', '127.0.0.1:0', '--scenes', scenesDir, '--threads', '2', '--quiet'],
      { stdio: ['ignore', 'pipe', 'inherit'] });
    let out = '';
    const timer = setTimeout(() => reject(new Error(`no 'listening on' from hardline serve: ${out}`)), 30000);
    p.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/listening on ([^\s]+):(\d+)/);
      if (m) { clearTimeout(timer); resolve({ process: p, port: Number(m[2]) }); }
    });
    p.on('exit', (code) => { clearTimeout(timer); reject(new Error(`hardline serve exited with ${code}: ${out}`)); });
  });
}
const require_fs = await import('node:fs');

async function waitFor(page, fn, arg, what, timeout = 15000) {
  try {
    return await page.waitForFunction(fn, arg, { timeout, polling: 50 });
  } catch (e) {
    const state = await page.evaluate(() => ({ c: window.hardline?.connection, s: window.hardline?.summary(), e: window.hardline?.lastError }));
    throw new Error(`timed out waiting for ${what} (${e.message.split("\n")[0]}); page state ${JSON.stringify(state)}`);
  }
}

// The middle half of the canvas as RGBA bytes (the frame is letterboxed; its middle is image).
const centerPixels = (page) => page.evaluate(() => {
  const c = document.getElementById('view');
  const x = Math.floor(c.width / 4), y = Math.floor(c.height / 4);
  const d = c.getContext('2d').getImageData(x, y, Math.floor(c.width / 2), Math.floor(c.height / 2)).data;
  return Array.from(d);
});
function meanAbsDiff(a, b) {
  let s = 0;
  for (let i = 0; i < a.length; ++i) s += Math.abs(a[i] - b[i]);
  return s / a.length;
}

try {
  const started = await startServer();
  server = started.process;
  const base = `http://127.0.0.1:${started.port}`;
  log(`hardline serve on ${base}`);

  context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
      '--disable-component-update', '--disable-sync'],
    viewport: { width: 800, height: 600 },
    deviceScaleFactor: 1,
    bypassCSP: true, // page.waitForFunction evaluates strings; the viewer itself runs under the server's CSP
  });
  const page = context.pages()[0] || (await context.newPage());
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(e.message));

  // 1. Frames arrive, at the requested rate: a turning camera (spin) makes every frame new.
  const fps = 10;
  // At most 10 % of the pixels per frame: this small frame would otherwise be traced whole
  // within its deadline, and the mask below would show nothing but traced pixels.
  // A token in the fragment (this server needs none) is kept for the tab and leaves the URL.
  await page.goto(`${base}/?scene=builtin:default&width=320&height=240&fps=${fps}&spin=40&ray_fraction=0.1#token=secret-in-the-url`);
  await waitFor(page, () => window.hardline && window.hardline.connection === 'open' && window.hardlineStats.framesDisplayed >= 3,
    null, 'the first frames');
  log('frames arrive');
  assert.ok(!page.url().includes('secret-in-the-url'), `the token leaves the address bar: ${page.url()}`);
  const options = await page.$$eval('#scene option', (os) => os.map((o) => o.value));
  assert.ok(options.includes('builtin:default'), `the scene picker lists builtin:default: ${options}`);
  assert.ok(await page.$eval('#tf-picker', (e) => e.hidden), 'no transfer-function picker for a mesh scene');
  await page.evaluate(() => window.hardline.reset());
  await page.waitForTimeout(3000);
  const paced = await page.evaluate(() => window.hardline.summary());
  log('paced', JSON.stringify({ received: paced.frames_received, fps: paced.displayed_fps, latency: paced.latency_ms }));
  const rate = paced.frames_received / paced.seconds;
  assert.ok(rate >= fps * 0.4, `frames arrive near ${fps} fps: got ${rate.toFixed(1)}`);
  assert.ok(rate <= fps * 1.3 + 1, `never faster than the requested ${fps} fps: got ${rate.toFixed(1)}`);
  assert.ok(paced.latency_ms.n > 0 && paced.latency_ms.p50 > 0, 'end-to-end latency is measured');
  const hudFps = Number(await page.textContent('#hud-fps'));
  assert.ok(hudFps > 0, `the HUD shows a displayed fps: ${hudFps}`);

  // 2. A drag orbits: the camera changes, and the next frames differ.
  await page.uncheck('#spin');
  // The frame on the canvas shows the last camera sent, fully refined.
  const settled = () => {
    const h = window.hardline.shownHeader;
    return h && Number(h.camera_seq) === window.hardline.sentSeq && h.converged && !window.hardline.cameraDirty;
  };
  await waitFor(page, settled, null, 'a still camera converging');
  const before = await centerPixels(page);
  const az0 = await page.evaluate(() => window.hardline.camera.azimuth);
  const box = await page.locator('#view').boundingBox();
  const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  for (let i = 1; i <= 10; ++i) { await page.mouse.move(cx + i * 15, cy + i * 3); await page.waitForTimeout(30); }
  await page.mouse.up();
  const az1 = await page.evaluate(() => window.hardline.camera.azimuth);
  assert.ok(Math.abs(az1 - az0) > 10, `the drag orbits the camera (azimuth ${az0.toFixed(1)} -> ${az1.toFixed(1)})`);
  await page.waitForTimeout(100);
  await waitFor(page, settled, null, 'frames of the dragged camera');
  const after = await centerPixels(page);
  const diff = meanAbsDiff(before, after);
  log(`drag: mean pixel difference ${diff.toFixed(2)} (mean level ${(before.reduce((s, v) => s + v, 0) / before.length).toFixed(1)}, azimuth ${az0.toFixed(1)} -> ${az1.toFixed(1)})`);
  assert.ok(diff > 3, `the image changes after a drag (mean abs difference ${diff.toFixed(2)})`);

  // 3. The traced-pixel mask: white traced, blue reused from earlier frames, black
  // reconstructed, dark red background.
  await page.check('input[name=view][value=mask]');
  await waitFor(page, () => window.hardline.shownView === 'mask', null, 'a mask frame');
  // A moving camera, so the mask shows a deadline frame (some pixels not traced).
  await page.check('#spin');
  await page.waitForTimeout(800);
  await page.uncheck('#spin');
  await page.waitForTimeout(100);
  const mask = await centerPixels(page);
  let pure = 0, white = 0, black = 0, red = 0, blue = 0;
  for (let i = 0; i < mask.length; i += 4) {
    const [r, g, b] = [mask[i], mask[i + 1], mask[i + 2]];
    if (r === 255 && g === 255 && b === 255) white++;
    else if (r === 0 && g === 0 && b === 0) black++;
    else if (r === 160 && g === 0 && b === 0) red++;
    else if (r === 40 && g === 120 && b === 255) blue++;
    else continue;
    pure++;
  }
  const n = mask.length / 4;
  log(`mask: ${(100 * pure / n).toFixed(1)} % pure (white ${white}, blue ${blue}, black ${black}, red ${red} of ${n})`);
  assert.ok(pure / n > 0.95, `the mask view is a mask: ${(100 * pure / n).toFixed(1)} % of pixels are white/blue/black/red`);
  assert.ok(white > 0 && (black > 0 || red > 0), 'the mask shows traced and other pixels');

  if (process.env.HARDLINE_E2E_SCREENSHOT) await page.screenshot({ path: process.env.HARDLINE_E2E_SCREENSHOT });

  // 4. The server goes away: the page says so and retries.
  server.kill('SIGKILL');
  await waitFor(page, () => {
    const s = document.getElementById('status');
    return !s.hidden && /lost|reconnect/i.test(s.textContent) && getComputedStyle(s).display !== 'none';
  }, null, 'the lost connection to be shown', 10000);
  const status = await page.textContent('#status');
  log(`shown: "${status}"`);
  assert.ok(['lost', 'connecting'].includes(await page.evaluate(() => window.hardline.connection)));

  assert.deepEqual(pageErrors, [], 'no errors in the page');
  log('PASS');
} catch (e) {
  console.error('FAIL:', e.stack || e.message);
  process.exitCode = 1;
} finally {
  if (context) await context.close().catch(() => {});
  if (server && server.exitCode === null) server.kill('SIGKILL');
  rmSync(scratch, { recursive: true, force: true });
}
