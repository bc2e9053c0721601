// A local HTTP server for the headless-Chromium checks (render.mjs, tiles_page.mjs):
// serves the file `resolve(pathname)` names, 404 where there is none.
import { createServer } from "node:http";
import { readFile } from "node:fs/promises";
import path from "node:path";

const types = {
  ".html": "text/html", ".js": "text/javascript", ".css": "text/css", ".png": "image/png",
  ".json": "application/json", ".glb": "model/gltf-binary",
};

// Starts the server on a free port of 127.0.0.1; resolves to { port, close }.
export async function serve(resolve) {
  const server = createServer(async (req, res) => {
    const url = new URL(req.url, "http://x");
    const file = resolve(decodeURIComponent(url.pathname));
    try {
      const body = await readFile(file);
      res.writeHead(200, { "content-type": types[path.extname(file)] || "application/octet-stream" });
      res.end(body);
    } catch {
      res.writeHead(404);
      res.end();
    }
  });
  await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
  return { port: server.address().port, close: () => server.close() };
}
