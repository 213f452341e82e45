// The fold viewer: the run's corrected and raw sequences (one glTF file, two animations) drawn by
// three.js, a timeline to scrub, play/pause, raw | corrected | side by side, an orbit camera, and
// the per-frame gap and penetration plot with a cursor and the keys' names. Everything it needs is
// in the page (see page.html); `window.viewer` is its interface for people and tests alike.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const data = JSON.parse(document.getElementById("data").textContent);
const $ = (id) => document.getElementById(id);
const GAP_FLOOR = 1e-16;

function decode(base64) {
  const bytes = Uint8Array.from(atob(base64), (c) => c.charCodeAt(0));
  return bytes.buffer;
}

function parse(buffer) {
  return new Promise((resolve, reject) => new GLTFLoader().parse(buffer, "", resolve, reject));
}

function lambert(root) {
  // The file's paper materials drawn with Lambert's law, as origami-anim's renderer shades them.
  root.traverse((o) => {
    if (o.isMesh && !o.material.isMeshBasicMaterial) {
      o.material = new THREE.MeshLambertMaterial({ color: o.material.color, side: THREE.FrontSide });
    }
  });
}

function stage(gltf, name) {
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(data.background);
  scene.add(gltf.scene);
  scene.add(new THREE.AmbientLight(0xffffff, data.ambient * Math.PI)); // three divides diffuse light by pi
  lambert(gltf.scene);
  const mixer = new THREE.AnimationMixer(gltf.scene);
  const clip = gltf.animations.find((a) => a.name === name);
  mixer.clipAction(clip).play();
  return { scene, mixer };
}

class Viewer {
  constructor(stages) {
    this.stages = stages; // {raw, corrected}
    this.n = data.frames;
    this.frame = 0;
    this.mode = "both";
    this.playing = false;
    this.renderer = new THREE.WebGLRenderer({ canvas: $("view"), antialias: true, preserveDrawingBuffer: true });
    this.renderer.setPixelRatio(1);
    this.renderer.outputColorSpace = THREE.SRGBColorSpace;
    const v = data.view;
    this.camera = new THREE.PerspectiveCamera(v.fov, 16 / 9, v.near, v.far);
    this.camera.position.fromArray(v.eye);
    this.camera.up.fromArray(v.up);
    this.controls = new OrbitControls(this.camera, $("view"));
    this.controls.target.fromArray(v.target);
    this.controls.update();
    this.controls.addEventListener("change", () => this.draw());
    for (const [direction, strength] of data.lights) { // lights ride with the camera, as in the renderer
      const light = new THREE.DirectionalLight(0xffffff, strength * Math.PI);
      light.position.fromArray(direction);
      this.camera.add(light);
      this.camera.add(light.target);
    }
    this.plot = new Plot($("plot"), this);
    this.bind();
    this.fit();
    this.setFrame(0);
  }

  bind() {
    const slider = $("timeline");
    slider.max = String(this.n - 1);
    slider.addEventListener("input", () => this.setFrame(Number(slider.value)));
    $("play").addEventListener("click", () => (this.playing ? this.pause() : this.play()));
    for (const mode of ["raw", "corrected", "both"]) {
      $(`mode-${mode}`).addEventListener("click", () => this.setMode(mode));
    }
    window.addEventListener("resize", () => this.fit());
    document.addEventListener("keydown", (e) => {
      if (e.key === " ") { e.preventDefault(); this.playing ? this.pause() : this.play(); }
      if (e.key === "ArrowRight") this.setFrame(Math.min(this.frame + 1, this.n - 1));
      if (e.key === "ArrowLeft") this.setFrame(Math.max(this.frame - 1, 0));
    });
    this.plot.canvas.addEventListener("pointerdown", (e) => {
      const scrub = (ev) => this.setFrame(this.plot.frameAt(ev.offsetX));
      scrub(e);
      this.plot.canvas.onpointermove = (ev) => ev.buttons && scrub(ev);
    });
  }

  fit(width, height) {
    const box = $("view").parentElement.getBoundingClientRect();
    this.resize(width || Math.max(64, Math.floor(box.width)), height || Math.max(64, Math.floor(box.height)));
  }

  resize(width, height) {
    this.width = width;
    this.height = height;
    this.renderer.setSize(width, height, true);
    this.plot.resize();
    this.draw();
  }

  setMode(mode) {
    this.mode = mode;
    for (const m of ["raw", "corrected", "both"]) $(`mode-${m}`).classList.toggle("on", m === mode);
    this.draw();
  }

  setFrame(k) {
    this.frame = Math.max(0, Math.min(this.n - 1, Math.round(k)));
    for (const s of Object.values(this.stages)) s.mixer.setTime(this.frame / data.fps);
    $("timeline").value = String(this.frame);
    $("frame").textContent = `frame ${this.frame} / ${this.n - 1}  ${data.captions[this.frame]}`;
    $("readout").textContent = `gap raw ${data.gap.raw[this.frame].toExponential(2)}, corrected ` +
      `${data.gap.corrected[this.frame].toExponential(2)}; penetrating pairs raw ${data.penetration.raw[this.frame]}, ` +
      `corrected ${data.penetration.corrected[this.frame]}`;
    this.plot.draw();
    this.draw();
  }

  play() {
    this.playing = true;
    $("play").textContent = "pause";
    if (this.frame >= this.n - 1) this.setFrame(0);
    let last = performance.now();
    let carried = 0;
    const step = (now) => {
      if (!this.playing) return;
      carried += ((now - last) / 1000) * data.fps;
      last = now;
      if (carried >= 1) {
        const next = this.frame + Math.floor(carried);
        carried -= Math.floor(carried);
        this.setFrame(next > this.n - 1 ? 0 : next);
      }
      requestAnimationFrame(step);
    };
    requestAnimationFrame(step);
  }

  pause() {
    this.playing = false;
    $("play").textContent = "play";
  }

  draw() {
    const r = this.renderer;
    const panes = this.mode === "both" ? ["raw", "corrected"] : [this.mode];
    const w = Math.floor(this.width / panes.length);
    r.setScissorTest(true);
    panes.forEach((name, i) => {
      r.setViewport(i * w, 0, w, this.height);
      r.setScissor(i * w, 0, w, this.height);
      this.camera.aspect = w / this.height;
      // The first view was fitted to a 16:9 pane: a narrower pane widens the vertical field of
      // view so that it still shows the fold's whole width.
      const fitted = data.view.aspect, tan = Math.tan((data.view.fov * Math.PI) / 360);
      this.camera.fov = (360 / Math.PI) * Math.atan(tan * Math.max(1, fitted / this.camera.aspect));
      this.camera.updateProjectionMatrix();
      const scene = this.stages[name].scene;
      scene.add(this.camera);
      r.render(scene, this.camera);
    });
    r.setScissorTest(false);
  }
}

class Plot {
  // Gap (log) and penetrating pairs per frame, raw red and corrected blue; keys as grey lines with
  // their names; the cursor at the current frame.
  constructor(canvas, viewer) {
    this.canvas = canvas;
    this.viewer = viewer;
    this.pad = 36;
  }

  resize() {
    const box = this.canvas.getBoundingClientRect();
    this.canvas.width = Math.max(64, Math.floor(box.width));
    this.canvas.height = Math.max(48, Math.floor(box.height));
    this.background = null;
  }

  x(k) {
    const n = this.viewer.n;
    return this.pad + (n > 1 ? k / (n - 1) : 0) * (this.canvas.width - 2 * this.pad);
  }

  frameAt(px) {
    const n = this.viewer.n;
    return Math.round(((px - this.pad) / (this.canvas.width - 2 * this.pad)) * (n - 1));
  }

  paint() {
    const c = document.createElement("canvas");
    c.width = this.canvas.width;
    c.height = this.canvas.height;
    const g = c.getContext("2d");
    const h = c.height;
    const gapTop = 14, gapBottom = Math.round(h * 0.62), penTop = gapBottom + 8, penBottom = h - 4;
    g.fillStyle = "#ffffff";
    g.fillRect(0, 0, c.width, h);
    g.font = "11px sans-serif";
    g.fillStyle = "#555";
    g.fillText("gap (log)", 2, gapTop + 4);
    g.fillText("crossings", 2, penTop + 10);
    data.keyFrames.forEach((k, i) => {
      g.strokeStyle = "#c8c8c8";
      g.beginPath(); g.moveTo(this.x(k), 0); g.lineTo(this.x(k), h); g.stroke();
      g.fillStyle = "#333";
      g.fillText(data.keyNames[i], Math.min(this.x(k) + 3, c.width - g.measureText(data.keyNames[i]).width - 2), 10);
    });
    const logMin = Math.log10(GAP_FLOOR);
    const gy = (v) => gapBottom - ((Math.log10(Math.max(v, GAP_FLOOR)) - logMin) / -logMin) * (gapBottom - gapTop);
    const maxPen = Math.max(1, ...data.penetration.raw, ...data.penetration.corrected);
    const py = (v) => penBottom - (v / maxPen) * (penBottom - penTop);
    for (const [name, colour] of [["raw", "#d62728"], ["corrected", "#1f77b4"]]) {
      g.strokeStyle = colour;
      g.lineWidth = 1.5;
      for (const [series, y] of [[data.gap[name], gy], [data.penetration[name], py]]) {
        g.beginPath();
        series.forEach((v, k) => (k ? g.lineTo(this.x(k), y(v)) : g.moveTo(this.x(k), y(v))));
        g.stroke();
      }
    }
    this.background = c;
  }

  draw() {
    if (!this.background) this.paint();
    const g = this.canvas.getContext("2d");
    g.drawImage(this.background, 0, 0);
    const x = Math.round(this.x(this.viewer.frame));
    g.fillStyle = CURSOR;
    g.fillRect(x - 1, 0, 2, this.canvas.height);
    this.cursor = x;
  }
}

const CURSOR = "#111111";

async function main() {
  const buffer = decode(data.glb);
  const [raw, corrected] = await Promise.all([parse(buffer), parse(buffer)]);
  const viewer = new Viewer({ raw: stage(raw, "raw"), corrected: stage(corrected, "corrected") });
  window.viewer = {
    get frame() { return viewer.frame; },
    get frames() { return viewer.n; },
    get mode() { return viewer.mode; },
    get playing() { return viewer.playing; },
    get cursor() { return viewer.plot.cursor; },
    plotX: (k) => Math.round(viewer.plot.x(k)),
    setFrame: (k) => viewer.setFrame(k),
    setMode: (m) => viewer.setMode(m),
    play: () => viewer.play(),
    pause: () => viewer.pause(),
    resize: (w, h) => viewer.resize(w, h),
    ready: true,
  };
  document.body.dataset.ready = "yes";
}

main().catch((e) => {
  document.body.dataset.ready = "failed";
  $("frame").textContent = `cannot show the fold: ${e}`;
  console.error(e);
});
