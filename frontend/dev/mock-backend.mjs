// DEV ONLY: a throwaway stand-in for the FastAPI backend, for looking at the UI
// without hardware. Not used by the build or the tests. No dependencies.
//
//   npm run build && npm run mock          # serves dist/ and a fake /api on :8765
//   MOCK_PORT=9000 npm run mock
//   REHAB_API=http://127.0.0.1:8765 npm run dev   # or use it behind the Vite dev server
//
// Fake behaviour: rig-1 (pneumatic, online), rig-2 (pneumatic, offline), exo-1, cable-1.
// K_ad > 20000 gives a FastAPI-style 422; a busy device gives 409; an unknown one 404.
import { createHash, randomUUID } from 'node:crypto';
import { createReadStream, existsSync, statSync } from 'node:fs';
import { createServer } from 'node:http';
import { extname, join, normalize } from 'node:path';
import { fileURLToPath } from 'node:url';

const PORT = Number(process.env.MOCK_PORT ?? 8765);
const DIST = fileURLToPath(new URL('../dist/', import.meta.url));
const PERIOD_S = 0.016;

const devices = [
  { id: 'rig-1', kind: 'pneumatic', online: true, site: 'demo', period_s: PERIOD_S, busy_session_id: null, info: { valves: 2 } },
  { id: 'rig-2', kind: 'pneumatic', online: false, site: 'demo', period_s: PERIOD_S, busy_session_id: null, info: {} },
  { id: 'exo-1', kind: 'knee_exo', online: true, site: 'ward 3', period_s: 0.002, busy_session_id: null, info: {} },
  { id: 'cable-1', kind: 'cable', online: true, site: 'ward 3', period_s: 0.004, busy_session_id: null, info: {} },
];
/** @type {Map<string, any>} */
const sessions = new Map();
/** @type {Map<string, Set<import('node:net').Socket>>} */
const sockets = new Map();

function json(res, status, body) {
  const text = JSON.stringify(body);
  res.writeHead(status, { 'Content-Type': 'application/json' });
  res.end(text);
}

async function readJson(req) {
  let raw = '';
  for await (const chunk of req) raw += chunk;
  try {
    return JSON.parse(raw);
  } catch {
    return undefined;
  }
}

function endSession(s, state, reason) {
  if (s.state !== 'running') return;
  s.state = state;
  s.stopped_at = new Date().toISOString();
  s.stop_reason = reason;
  s.device_flags.safe_state = true;
  if (state === 'estopped') s.device_flags.estop_latched = true;
  const dev = devices.find((d) => d.id === s.device_id);
  if (dev) dev.busy_session_id = null;
  clearInterval(s._timer);
  for (const sock of sockets.get(s.id) ?? []) {
    wsSend(sock, { type: 'session', session: publicSession(s) });
    wsClose(sock);
  }
  sockets.delete(s.id);
}

function publicSession(s) {
  const { _timer, _t, _x, ...rest } = s;
  return rest;
}

function desired(s, t) {
  const { kind, amplitude_m: a, frequency_hz: f } = s.trajectory;
  if (kind === 'sine') return a * Math.sin(2 * Math.PI * (f ?? 0.2) * t);
  if (kind === 'step') return Math.floor(t / 3) % 2 ? a : 0;
  return a;
}

function startSimulation(s) {
  s._t = 0;
  s._x = 0;
  let lastSessionMsg = 0;
  const errs = [];
  s._timer = setInterval(() => {
    const batch = { t_s: [], x_d_m: [], x_c_m: [], x_m: [], force_N: [] };
    const n = 2 + (Math.random() < 0.5 ? 1 : 0);
    for (let i = 0; i < n; i++) {
      s._t += PERIOD_S;
      const xd = desired(s, s._t);
      const force = 8 * Math.sin(2 * Math.PI * 0.13 * s._t) + (Math.random() - 0.5);
      const xc = xd + force / s.gains.K_ad_N_per_m;
      s._x += (xc - s._x) * 0.25;
      batch.t_s.push(s._t);
      batch.x_d_m.push(xd);
      batch.x_c_m.push(xc);
      batch.x_m.push(s._x + (Math.random() - 0.5) * 0.0003);
      batch.force_N.push(force);
      s.stats.frames++;
      errs.push(Math.abs(Math.random() * 0.0004));
      if (Math.random() < 0.002) s.stats.rejected[['nan', 'range', 'stale', 'gap', 'decode'][Math.floor(Math.random() * 5)]]++;
      if (Math.random() < 0.001) s.stats.missed_deadlines++;
    }
    for (const sock of sockets.get(s.id) ?? []) wsSend(sock, { type: 'telemetry', samples: batch });
    if (Date.now() - lastSessionMsg > 1000) {
      lastSessionMsg = Date.now();
      const sorted = errs.slice(-500).sort((a, b) => a - b);
      s.stats.period_error_p99_s = sorted[Math.floor(sorted.length * 0.99)] ?? null;
      for (const sock of sockets.get(s.id) ?? []) wsSend(sock, { type: 'session', session: publicSession(s) });
    }
  }, 40);
}

async function api(req, res, path) {
  if (req.method === 'GET' && path === '/api/health') return json(res, 200, { status: 'ok' });
  if (req.method === 'GET' && path === '/api/devices') return json(res, 200, devices);
  if (req.method === 'GET' && path === '/api/sessions') return json(res, 200, [...sessions.values()].map(publicSession));
  if (req.method === 'POST' && path === '/api/sessions') {
    const body = await readJson(req);
    if (!body || typeof body !== 'object') return json(res, 422, { detail: [{ loc: ['body'], msg: 'Field required', type: 'missing' }] });
    if ((body.gains?.K_ad_N_per_m ?? 0) > 20000)
      return json(res, 422, {
        detail: [{ loc: ['body', 'gains', 'K_ad_N_per_m'], msg: 'Input should be less than or equal to 20000', type: 'less_than_equal' }],
      });
    const dev = devices.find((d) => d.id === body.device_id);
    if (!dev) return json(res, 404, { detail: `unknown device '${body.device_id}'` });
    if (!dev.online) return json(res, 409, { detail: `device '${dev.id}' is offline` });
    if (dev.busy_session_id) return json(res, 409, { detail: `device '${dev.id}' is busy with session ${dev.busy_session_id}` });
    const s = {
      id: randomUUID(),
      device_id: dev.id,
      mode: body.mode,
      state: 'running',
      gains: body.gains,
      trajectory: body.trajectory,
      started_at: new Date().toISOString(),
      stopped_at: null,
      stop_reason: null,
      stats: { frames: 0, missed_deadlines: 0, period_error_p99_s: null, rejected: { nan: 0, range: 0, stale: 0, gap: 0, decode: 0 } },
      device_flags: { safe_state: false, estop_latched: false, watchdog_tripped: false },
    };
    sessions.set(s.id, s);
    dev.busy_session_id = s.id;
    startSimulation(s);
    return json(res, 201, publicSession(s));
  }
  const m = path.match(/^\/api\/sessions\/([^/]+)(?:\/(stop|estop))?$/);
  if (m) {
    const s = sessions.get(decodeURIComponent(m[1]));
    if (!s) return json(res, 404, { detail: 'session not found' });
    if (req.method === 'GET' && !m[2]) return json(res, 200, publicSession(s));
    if (req.method === 'POST' && m[2] === 'stop') endSession(s, 'stopped', 'operator stop');
    else if (req.method === 'POST' && m[2] === 'estop') endSession(s, 'estopped', 'operator e-stop');
    else return json(res, 405, { detail: 'Method Not Allowed' });
    return json(res, 200, publicSession(s));
  }
  return json(res, 404, { detail: 'Not Found' });
}

const TYPES = { '.html': 'text/html', '.js': 'text/javascript', '.css': 'text/css', '.svg': 'image/svg+xml' };

function serveStatic(res, path) {
  let file = normalize(join(DIST, path));
  if (!file.startsWith(DIST) || !existsSync(file) || statSync(file).isDirectory()) file = join(DIST, 'index.html');
  if (!existsSync(file)) return json(res, 404, { detail: 'run `npm run build` first' });
  res.writeHead(200, { 'Content-Type': TYPES[extname(file)] ?? 'application/octet-stream' });
  createReadStream(file).pipe(res);
}

// --- Minimal WebSocket (RFC 6455) server side: text frames out, close frames in. ---
function wsSend(sock, obj) {
  const payload = Buffer.from(JSON.stringify(obj));
  const len = payload.length;
  const head = len < 126 ? Buffer.from([0x81, len]) : len < 65536 ? Buffer.alloc(4) : Buffer.alloc(10);
  if (len >= 126 && len < 65536) {
    head[0] = 0x81;
    head[1] = 126;
    head.writeUInt16BE(len, 2);
  } else if (len >= 65536) {
    head[0] = 0x81;
    head[1] = 127;
    head.writeBigUInt64BE(BigInt(len), 2);
  }
  if (!sock.destroyed) sock.write(Buffer.concat([head, payload]));
}

function wsClose(sock) {
  if (!sock.destroyed) sock.end(Buffer.from([0x88, 0x02, 0x03, 0xe8])); // 1000 normal
}

const server = createServer((req, res) => {
  const path = new URL(req.url ?? '/', 'http://x').pathname;
  if (path.startsWith('/api/')) {
    api(req, res, path).catch((err) => json(res, 500, { detail: String(err) }));
  } else serveStatic(res, path);
});

server.on('upgrade', (req, sock) => {
  const path = new URL(req.url ?? '/', 'http://x').pathname;
  const m = path.match(/^\/api\/sessions\/([^/]+)\/stream$/);
  const key = req.headers['sec-websocket-key'];
  const s = m && sessions.get(decodeURIComponent(m[1]));
  if (!m || !key || !s) {
    sock.end('HTTP/1.1 404 Not Found\r\n\r\n');
    return;
  }
  const accept = createHash('sha1').update(`${key}258EAFA5-E914-47DA-95CA-C5AB0DC85B11`).digest('base64');
  sock.write(`HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Accept: ${accept}\r\n\r\n`);
  wsSend(sock, { type: 'session', session: publicSession(s) });
  if (s.state !== 'running') return wsClose(sock);
  if (!sockets.has(s.id)) sockets.set(s.id, new Set());
  sockets.get(s.id).add(sock);
  const drop = () => sockets.get(s.id)?.delete(sock);
  sock.on('data', (buf) => {
    if ((buf[0] & 0x0f) === 0x8) {
      wsClose(sock);
      drop();
    }
  });
  sock.on('close', drop);
  sock.on('error', drop);
});

server.listen(PORT, '127.0.0.1', () => console.log(`mock backend on http://127.0.0.1:${PORT}`));
