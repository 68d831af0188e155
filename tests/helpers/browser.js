// Headless Chromium for tests and benchmarks: a loopback static server over the repository
// (cross-origin isolated like the app's dev server) and a launcher with the SwiftShader WebGL flags.
//
//   const server = await serveRepo({ '/frames.rgba': bytes });   // extra in-memory routes
//   const browser = await launchChromium();
//   const page = await browser.newPage();
//   await page.goto(server.url('/tests/browser/avatar-render.html'));
import { createServer } from 'node:http';
import { existsSync, readFileSync, statSync } from 'node:fs';
import { extname, join, normalize } from 'node:path';
import { ROOT } from './fixtures.js';

export const CHROMIUM = process.env.AUMOTION_CHROMIUM ?? '/usr/bin/chromium';
export const HAVE_CHROMIUM = existsSync(CHROMIUM);
export const SKIP_CHROMIUM = HAVE_CHROMIUM ? false : `needs Chromium at ${CHROMIUM} (apt-get install chromium)`;

export const CHROMIUM_ARGS = ['--no-sandbox', '--disable-background-networking', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'];

const MIME = {
  '.html': 'text/html', '.js': 'text/javascript', '.mjs': 'text/javascript', '.css': 'text/css', '.wasm': 'application/wasm',
  '.json': 'application/json', '.glb': 'model/gltf-binary', '.gltf': 'model/gltf+json', '.png': 'image/png', '.jpg': 'image/jpeg',
  '.onnx': 'application/octet-stream', '.bin': 'application/octet-stream', '.task': 'application/octet-stream', '.mp4': 'video/mp4',
};

const ISOLATION = { 'Cross-Origin-Opener-Policy': 'same-origin', 'Cross-Origin-Embedder-Policy': 'require-corp' };

/**
 * Serves `root` (default: the repository) on 127.0.0.1 with COOP/COEP, plus in-memory `routes`
 * (path -> Buffer | { body, type }). `headers` are added to every response (e.g. a CSP).
 * `server.requests` lists the request paths; `server.responses` the same with the body bytes sent
 * ({ path, status, bytes }), e.g. to count what a page downloads.
 * @returns {Promise<import('node:http').Server & { url(path: string): string, requests: string[], responses: { path: string, status: number, bytes: number }[] }>}
 */
export function serveRepo(routes = {}, { root = ROOT, isolated = true, headers = {} } = {}) {
  const requests = [], responses = [];
  const server = createServer((req, res) => {
    const base = { ...(isolated ? ISOLATION : {}), ...headers };
    const path = decodeURIComponent(new URL(req.url, 'http://x').pathname);
    requests.push(path);
    const route = routes[path];
    if (route) {
      const body = Buffer.isBuffer(route) || route instanceof Uint8Array ? route : route.body;
      const type = route.type ?? MIME[extname(path)] ?? 'application/octet-stream';
      responses.push({ path, status: 200, bytes: body.length });
      return res.writeHead(200, { ...base, 'Content-Type': type }).end(body);
    }
    let file = normalize(join(root, path));
    if (existsSync(file) && statSync(file).isDirectory()) file = join(file, 'index.html');
    if (!file.startsWith(root) || !existsSync(file) || statSync(file).isDirectory()) {
      responses.push({ path, status: 404, bytes: 0 });
      return res.writeHead(404, base).end();
    }
    const body = readFileSync(file);
    responses.push({ path, status: 200, bytes: body.length });
    res.writeHead(200, { ...base, 'Content-Type': MIME[extname(file)] ?? 'application/octet-stream' }).end(body);
  });
  server.requests = requests;
  server.responses = responses;
  server.url = (p) => `http://127.0.0.1:${server.address().port}${p}`;
  return new Promise((resolve) => server.listen(0, '127.0.0.1', () => resolve(server)));
}

/** Launches headless Chromium (playwright-core) with WebGL through SwiftShader; `args` are added. */
export async function launchChromium(args = []) {
  const { chromium } = await import('playwright-core');
  return chromium.launch({ executablePath: CHROMIUM, args: [...CHROMIUM_ARGS, ...args] });
}

/** An import map that resolves the package's bare imports to node_modules, for plain test pages. */
export const IMPORT_MAP = {
  imports: {
    'onnxruntime-web': '/node_modules/onnxruntime-web/dist/ort.bundle.min.mjs',
    'onnxruntime-web/wasm': '/node_modules/onnxruntime-web/dist/ort.wasm.bundle.min.mjs',
    three: '/node_modules/three/build/three.module.js',
    'three/examples/jsm/': '/node_modules/three/examples/jsm/',
    'three/addons/': '/node_modules/three/examples/jsm/',
    mediabunny: '/node_modules/mediabunny/dist/bundles/mediabunny.mjs',
    '@gltf-transform/core': '/node_modules/@gltf-transform/core/dist/index.js',
    '@gltf-transform/extensions': '/node_modules/@gltf-transform/extensions/dist/index.js',
    'property-graph': '/node_modules/property-graph/dist/index.mjs',
    'ktx-parse': '/node_modules/ktx-parse/dist/ktx-parse.modern.js',
    'meshoptimizer/decoder': '/node_modules/meshoptimizer/meshopt_decoder.mjs',
    'meshoptimizer/encoder': '/node_modules/meshoptimizer/meshopt_encoder.js',
    '@pixiv/three-vrm': '/node_modules/@pixiv/three-vrm/lib/three-vrm.module.js',
  },
};
