// hexroad teleop: keyboard (arrows / WASD) and the browser Gamepad API drive the robot over REST.
// While a key or the stick is held, POST /api/teleop is repeated every SEND_MS (well inside the
// server's deadman); releasing sends (0, 0) at once. Losing focus, hiding the page or losing the
// status stream sends (0, 0) and POST /api/stop. A dead browser sends nothing: the deadman stops it.
"use strict";

const SEND_MS = 100;
const DEADZONE = 0.15;
const held = new Set();          // "up" | "down" | "left" | "right"
let limits = { speed: 0.03, turn_rate: 0.15 };
let status = null;
let connected = false;
let lastSent = [0, 0];
let padActive = false;
let taking = null;               // pending promise: switching to teleop mode and starting

const $ = (id) => document.getElementById(id);
const KEYMAP = {
  ArrowUp: "up", KeyW: "up", ArrowDown: "down", KeyS: "down",
  ArrowLeft: "left", KeyA: "left", ArrowRight: "right", KeyD: "right",
};

function msg(text) { $("msg").textContent = text || ""; }

async function api(method, path, body) {
  const opts = { method, headers: {} };
  if (body !== undefined) { opts.headers["Content-Type"] = "application/json"; opts.body = JSON.stringify(body); }
  const r = await fetch(path, opts);
  let data = null;
  try { data = await r.json(); } catch (e) { /* no body */ }
  if (!r.ok) { throw new Error((data && data.detail) || `${r.status} ${r.statusText}`); }
  return data;
}

async function takeControl() {
  // First drive input: teleop mode and walking, once.
  if (status && status.mode === "teleop" && status.running) return;
  if (!taking) {
    taking = (async () => {
      // Mode teleop walks; POST /api/start would take autonomous mode.
      await api("PUT", "/api/mode", { mode: "teleop" });
    })().catch((e) => msg(e.message)).finally(() => { setTimeout(() => { taking = null; }, 500); });
  }
  return taking;
}

function keyCommand() {
  const scale = parseFloat($("speedScale").value);
  let v = 0, w = 0;
  if (held.has("up")) v += 1;
  if (held.has("down")) v -= 1;
  if (held.has("left")) w += 1;
  if (held.has("right")) w -= 1;
  return [v * limits.speed * scale, w * limits.turn_rate * scale];
}

function padCommand() {
  const pads = navigator.getGamepads ? Array.from(navigator.getGamepads()).filter(Boolean) : [];
  if (!pads.length) { $("pad").textContent = "no gamepad"; $("pad").className = "badge"; return null; }
  const p = pads[0];
  $("pad").textContent = "gamepad: " + p.id.slice(0, 24); $("pad").className = "badge ok";
  if (p.buttons[1] && p.buttons[1].pressed) { stopAll("gamepad B"); return [0, 0]; }
  const dz = (a) => (Math.abs(a) < DEADZONE ? 0 : (a - Math.sign(a) * DEADZONE) / (1 - DEADZONE));
  const fwd = -dz(p.axes[1] || 0), turn = -dz(p.axes[0] || 0);
  const scale = parseFloat($("speedScale").value);
  return [fwd * limits.speed * scale, turn * limits.turn_rate * scale];
}

function currentCommand() {
  let [v, w] = keyCommand();
  const pc = padCommand();
  if (pc && (pc[0] !== 0 || pc[1] !== 0)) { [v, w] = pc; padActive = true; }
  else if (pc && padActive) { padActive = false; }
  return [v, w];
}

async function send(v, w) {
  lastSent = [v, w];
  $("cmd").textContent = `v ${v.toFixed(3)} m/s · ω ${w.toFixed(3)} rad/s`;
  try { await api("POST", "/api/teleop", { speed: v, turn_rate: w }); }
  catch (e) { msg("teleop: " + e.message); }
}

function driving() { const [v, w] = currentCommand(); return v !== 0 || w !== 0; }

// Repeat while driving; one zero command on release.
setInterval(() => {
  const [v, w] = currentCommand();
  const moving = v !== 0 || w !== 0;
  if (moving) {
    takeControl();
    send(v, w);
  } else if (lastSent[0] !== 0 || lastSent[1] !== 0) {
    send(0, 0);
  }
}, SEND_MS);

function render() {
  document.querySelectorAll("#keys .key").forEach((b) => b.classList.toggle("on", held.has(b.dataset.key)));
}

function stopAll(why) {
  held.clear(); render();
  lastSent = [0, 0];
  $("cmd").textContent = "v 0.000 m/s · ω 0.000 rad/s";
  api("POST", "/api/teleop", { speed: 0, turn_rate: 0 }).catch(() => {});
  api("POST", "/api/stop").catch(() => {});
  if (why) msg("stopped: " + why);
}

window.addEventListener("keydown", (e) => {
  if (e.code === "Space") { e.preventDefault(); stopAll("space"); return; }
  const k = KEYMAP[e.code];
  if (!k) return;
  e.preventDefault();
  if (!held.has(k)) { held.add(k); render(); msg(""); const [v, w] = keyCommand(); takeControl(); send(v, w); }
});
window.addEventListener("keyup", (e) => {
  const k = KEYMAP[e.code];
  if (!k) return;
  e.preventDefault();
  held.delete(k); render();
  if (held.size === 0 && !padActive) send(0, 0);
  else { const [v, w] = keyCommand(); send(v, w); }
});
window.addEventListener("blur", () => { if (driving() || lastSent[0] || lastSent[1]) stopAll("page lost focus"); });
document.addEventListener("visibilitychange", () => { if (document.hidden) stopAll("page hidden"); });
window.addEventListener("pagehide", () => {
  navigator.sendBeacon && navigator.sendBeacon("/api/stop");
});

// On-screen keys: pointer down/up act like the keyboard.
document.querySelectorAll("#keys .key").forEach((b) => {
  const k = b.dataset.key;
  b.addEventListener("pointerdown", (e) => { e.preventDefault(); held.add(k); render(); takeControl(); const [v, w] = keyCommand(); send(v, w); });
  const up = () => { if (held.delete(k)) { render(); const [v, w] = keyCommand(); send(v, w); } };
  b.addEventListener("pointerup", up); b.addEventListener("pointerleave", up); b.addEventListener("pointercancel", up);
});
$("start").addEventListener("click", async () => {
  try { await api("PUT", "/api/mode", { mode: "teleop" }); msg(""); }
  catch (e) { msg(e.message); }
});
$("stop").addEventListener("click", () => stopAll("STOP button"));

function showStatus(s) {
  status = s;
  $("s-mode").textContent = s.mode;
  $("s-running").textContent = s.running ? "yes" : "no";
  $("s-active").textContent = s.active_controller;
  $("s-terrain").textContent = `${s.terrain} / ${s.true_terrain ?? "–"}`;
  $("s-quality").textContent = s.image_quality.toFixed(2);
  $("s-steering").textContent = `v ${s.steering.v.toFixed(3)} m/s, ω ${s.steering.omega.toFixed(3)} rad/s`;
  $("s-pose").textContent = s.pose ? `x ${s.pose.x.toFixed(3)} m, y ${s.pose.y.toFixed(3)} m, ${s.pose.heading_deg.toFixed(1)}°` : "–";
  $("s-cycle").textContent = s.gait_cycle;
}

// The camera with the road mask and path: a new frame (the status' frame_index) is fetched once the
// last one has arrived, at most every CAMERA_MS; a slow link drops frames, it never queues them.
const CAMERA_MS = 200;
let cameraShown = null, cameraBusy = false;
async function refreshCamera() {
  if (cameraBusy || !status || status.frame_index === null || status.frame_index === cameraShown) return;
  cameraBusy = true;
  const index = status.frame_index;
  try {
    const r = await fetch("/api/camera.jpg?overlay=true", { headers: {} });
    if (r.ok) {
      const url = URL.createObjectURL(await r.blob());
      const img = $("camera"), old = img.src;
      img.onload = () => { if (old && old.startsWith("blob:")) URL.revokeObjectURL(old); };
      img.src = url;
      cameraShown = index;
      $("cam-note").textContent = `frame ${r.headers.get("X-Frame-Index") ?? index}`;
    }
  } catch (e) { /* the status stream reports a lost connection */ }
  finally { cameraBusy = false; }
}
setInterval(refreshCamera, CAMERA_MS);

function setConnected(ok) {
  if (connected && !ok) { held.clear(); render(); lastSent = [0, 0]; msg("connection lost: stopped (the server's deadman halts the robot)"); }
  connected = ok;
  $("conn").textContent = ok ? "connected" : "disconnected";
  $("conn").className = "badge " + (ok ? "ok" : "bad");
}

function openStream() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/api/stream?hz=10");
  ws.onopen = () => setConnected(true);
  ws.onmessage = (ev) => { try { showStatus(JSON.parse(ev.data)); } catch (e) { /* ignore */ } };
  ws.onclose = () => { setConnected(false); setTimeout(openStream, 1000); };
  ws.onerror = () => ws.close();
}

api("GET", "/api/info").then((info) => {
  limits = info.teleop_limits;
  $("deadman").textContent = info.deadman_s;
}).catch((e) => msg(e.message));
openStream();
