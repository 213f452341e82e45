// Headless Chromium (Debian's, driven by playwright-core) draws one frame of a glTF file with
// three.js' GLTFLoader. Usage: node three_frame.js FILE.glb PARAMS.json OUT.png; prints what it loaded.
const fs = require("fs");
const os = require("os");
const path = require("path");
const { chromium } = require("playwright-core");

const [file, paramsFile, out] = process.argv.slice(2);
const params = JSON.parse(fs.readFileSync(paramsFile, "utf8"));
const here = __dirname;
const types = { ".html": "text/html", ".js": "text/javascript", ".glb": "model/gltf-binary" };

(async () => {
  const profile = fs.mkdtempSync(path.join(os.tmpdir(), "origami-anim-chromium-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
           "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run"],
  });
  try {
    const page = await context.newPage();
    page.on("pageerror", (e) => console.error(`page error: ${e}`));
    await page.route("http://clients.local/**", (route) => {
      const url = new URL(route.request().url());
      const local = url.pathname === "/model.glb" ? file : path.join(here, decodeURIComponent(url.pathname));
      if (!fs.existsSync(local)) return route.fulfill({ status: 404, body: "not found" });
      route.fulfill({ status: 200, body: fs.readFileSync(local),
                      contentType: types[path.extname(local)] || "application/octet-stream" });
    });
    await page.goto("http://clients.local/three_page.html");
    await page.waitForFunction(() => window.ready === true);
    const result = await page.evaluate((p) => window.renderFrame(p), { ...params, url: "/model.glb" });
    fs.writeFileSync(out, Buffer.from(result.png.split(",")[1], "base64"));
    delete result.png;
    console.log(JSON.stringify(result));
  } finally {
    await context.close();
    fs.rmSync(profile, { recursive: true, force: true });
  }
})().catch((e) => { console.error(String(e)); process.exit(1); });
