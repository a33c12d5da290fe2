// Renders a `prtbake view` page in headless Chromium (the system browser, Debian's `chromium`,
// driven by puppeteer-core: nothing is downloaded) with WebGL2 on SwiftShader (CPU), and writes
// the linear radiance and coverage the page reads back from its float render target.
//   node tests/node/render_page.mjs SPEC.json
// SPEC: {"page": "DIR/index.html", "shots": [{"width", "height", "camera": [az, el, dist],
//        "rotateLight": ["x:-90", ...], "out": "shot.f32", "depth": "shot_depth.f32" (optional),
//        "png": "shot.png" (optional), "materialx": {"vertex", "pixel", "uniforms", "light"} and
//        "materialxOut": "mtlx.f32" (optional: MaterialX's generated ESSL drawn by the page)}]}
// Each `out` gets width*height RGBA float32 values (little endian, row 0 on top), `depth` the
// same layout with the depth along the view direction in R and coverage in A; stdout gets
// one JSON line per shot ({out, width, height, float, webgl}).
import { readFileSync, writeFileSync, mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, resolve } from "node:path";
import { pathToFileURL } from "node:url";
import puppeteer from "puppeteer-core";

const spec = JSON.parse(readFileSync(process.argv[2], "utf8"));
const profile = mkdtempSync(join(tmpdir(), "prtbake-chromium-"));
const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
  headless: true,
  userDataDir: profile,
  args: [
    "--headless=new",
    // As root (CI) Chromium's sandbox cannot start.
    "--no-sandbox",
    // WebGL2 on the CPU: ANGLE's SwiftShader backend (no GPU on the test machines).
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
    // The machine has no network: nothing may try to reach one.
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
    "--no-first-run",
    "--no-default-browser-check",
    "--metrics-recording-only",
  ],
});
try {
  const page = await browser.newPage();
  const errors = [];
  page.on("pageerror", (e) => errors.push(String(e)));
  page.on("console", (m) => m.type() === "error" && errors.push(m.text()));
  // The page must need no request but its own file.
  await page.setRequestInterception(true);
  page.on("request", (r) => (r.url().startsWith("file:") || r.url().startsWith("data:") ? r.continue() : (errors.push(`request ${r.url()}`), r.abort())));
  await page.goto(pathToFileURL(resolve(spec.page)).href, { waitUntil: "load" });
  await page.waitForFunction(() => window.prtbake !== undefined, { timeout: 60000 });
  const state = await page.evaluate(() => ({ error: window.prtbake.error, floatTargets: window.prtbake.floatTargets }));
  if (state.error) throw new Error(`the page could not draw: ${state.error}`);
  const webgl = await page.evaluate(() => {
    const gl = document.createElement("canvas").getContext("webgl2");
    const ext = gl.getExtension("WEBGL_debug_renderer_info");
    return `${ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER)}; SUBPIXEL_BITS ${gl.getParameter(gl.SUBPIXEL_BITS)}`;
  });
  for (const shot of spec.shots) {
    const r = await page.evaluate((s) => window.prtbake.renderLinear(s), shot);
    writeFileSync(shot.out, Buffer.from(r.rgba, "base64"));
    if (shot.depth) writeFileSync(shot.depth, Buffer.from(r.depth, "base64"));
    if (shot.materialxOut) writeFileSync(shot.materialxOut, Buffer.from(r.materialx, "base64"));
    if (shot.png) await (await page.$("#view")).screenshot({ path: shot.png });
    console.log(JSON.stringify({ out: shot.out, width: r.width, height: r.height, float: r.float, webgl }));
  }
  if (errors.length) throw new Error(`page errors: ${errors.join("; ")}`);
} finally {
  await browser.close();
  rmSync(profile, { recursive: true, force: true });
}
