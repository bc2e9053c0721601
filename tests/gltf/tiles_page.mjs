// Opens a `drape tiles` page (index.html) in headless Chromium (Debian's, driven by
// puppeteer-core), served over a local HTTP server as a user would serve it, waits for
// Leaflet to load the tiles, writes a screenshot and prints a JSON report: tiles
// loaded, the legend's width, the tooltip shown with the pointer on a spot (its layer,
// value and units), and every page error or failed request.
//
// usage: node tests/gltf/tiles_page.mjs TILES/index.html OUT.png
// CHROMIUM overrides the browser path (default /usr/bin/chromium).
import path from "node:path";
import puppeteer from "puppeteer-core";
import { serve } from "./serve.mjs";

const [page_path, out] = process.argv.slice(2);
if (!out) {
  console.error("usage: node tiles_page.mjs TILES/index.html OUT.png");
  process.exit(2);
}
const root = path.dirname(path.resolve(page_path));
const server = await serve((pathname) => path.join(root, path.normalize(pathname)));
const port = server.port;
const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  args: ["--no-sandbox", "--disable-dev-shm-usage"],
});
let code = 0;
const errors = [];
try {
  const page = await browser.newPage();
  page.on("pageerror", (e) => errors.push(`page error: ${e}`));
  page.on("requestfailed", (r) => errors.push(`failed: ${r.url()} ${r.failure()?.errorText}`));
  page.on("response", (r) => { if (r.status() >= 400) errors.push(`HTTP ${r.status()}: ${r.url()}`); });
  await page.setViewport({ width: 900, height: 700 });
  await page.goto(`http://127.0.0.1:${port}/${path.basename(page_path)}`);
  await page.waitForFunction("window.drapeTilesLoaded === true", { timeout: 60000 });
  const loaded = await page.evaluate(() => document.querySelectorAll("img.leaflet-tile-loaded").length);
  const legend = await page.evaluate(() => {
    const img = document.querySelector(".drape-legend img");
    return img && img.complete ? img.naturalWidth : 0;
  });
  // rest the pointer on the spot nearest the map's centre: its tooltip names it
  const at = await page.evaluate(() => {
    if (!window.drapeSpots || !window.drapeSpots.length) return null;
    const size = map.getSize();
    let best = null;
    for (const [lat, lon, , label] of window.drapeSpots) {
      const p = map.latLngToContainerPoint([lat, lon]);
      const d = Math.hypot(p.x - size.x / 2, p.y - size.y / 2);
      if (!best || d < best.d) best = { x: p.x, y: p.y, d, label };
    }
    return best;
  });
  let hover = null;
  if (at) {
    await page.mouse.move(at.x, at.y);
    await new Promise((r) => setTimeout(r, 300));
    await page.mouse.move(at.x + 0.5, at.y + 0.5);
    hover = await page.evaluate(() => {
      const t = document.querySelector(".leaflet-tooltip");
      return t ? t.textContent : null;
    });
  }
  const spots = await page.evaluate(() => window.drapeSpotCount || 0);
  await page.screenshot({ path: out });
  console.log(JSON.stringify({ loaded, legend, spots, hover, errors }));
} catch (e) {
  console.error(`page check failed: ${e.stack || e}; ${JSON.stringify(errors)}`);
  code = 1;
} finally {
  await browser.close();
  server.close();
}
process.exit(code);
