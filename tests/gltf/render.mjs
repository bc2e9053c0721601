// Renders a glTF with three.js inside headless Chromium (Debian's, driven by
// puppeteer-core; WebGL on SwiftShader) and writes the canvas as PNG.
//
// usage: node tests/gltf/render.mjs MODEL.glb WIDTH HEIGHT lit|normal OUT.png
//   lit:    the file's material, camera and KHR_lights_punctual lights (+ drape's ambient)
//   normal: view-space normals from MeshNormalMaterial with the file's normal map
//           (RGB = 0.5 n + 0.5, linear)
// CHROMIUM overrides the browser path (default /usr/bin/chromium).
import { writeFile } from "node:fs/promises";
import path from "node:path";
import { fileURLToPath } from "node:url";
import puppeteer from "puppeteer-core";
import { serve } from "./serve.mjs";

const [model, width, height, mode, out] = process.argv.slice(2);
if (!out || !["lit", "normal"].includes(mode)) {
  console.error("usage: node render.mjs MODEL.glb WIDTH HEIGHT lit|normal OUT.png");
  process.exit(2);
}
const here = path.dirname(fileURLToPath(import.meta.url));
const server = await serve((pathname) =>
  pathname === "/model.glb" ? path.resolve(model) : path.join(here, path.normalize(pathname)));
const port = server.port;
const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  args: ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist",
         "--disable-dev-shm-usage"],
});
let code = 0;
try {
  const page = await browser.newPage();
  page.on("console", (m) => console.error(`chromium: ${m.text()}`));
  page.on("pageerror", (e) => console.error(`chromium page error: ${e}`));
  await page.setViewport({ width: Number(width), height: Number(height) });
  await page.goto(`http://127.0.0.1:${port}/page.html?model=/model.glb&width=${width}&height=${height}&mode=${mode}`);
  await page.waitForFunction("window.result !== undefined", { timeout: 120000 });
  const r = await page.evaluate("window.result");
  if (!r.ok) throw new Error(r.error);
  await writeFile(out, Buffer.from(r.png.split(",")[1], "base64"));
  console.log(JSON.stringify({ out, meshes: r.meshes, tangents: r.tangents, lights: r.lights, camera: r.camera }));
} catch (e) {
  console.error(`render failed: ${e.stack || e}`);
  code = 1;
} finally {
  await browser.close();
  server.close();
}
process.exit(code);
