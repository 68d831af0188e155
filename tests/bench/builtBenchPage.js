// The bench page as a production build, the way the app ships (vite build): our pipeline and
// MediaPipe each a chunk that the page loads by dynamic import, their WASM and models emitted
// beside them with hashed names. MediaPipe's own package is a single bundled module, so a cold start
// of our source modules (a dozen files fetched import by import) against it measures the module
// graph, not the pipelines: the bench reports both.
//
//   const { routes, page, scaffold } = await buildBenchPage(html);  // routes for serveRepo
import { join, relative } from 'node:path';
import { ROOT } from '../helpers/fixtures.js';

/** Where the built page is served. */
const BUILT_BASE = '/app/';

/**
 * @param {string} html the bench page with its import map filled in (a build resolves bare imports
 *   itself, so the map is emptied)
 * @returns {Promise<{ routes: Record<string, Buffer>, page: string, scaffold: Set<string> }>} in-memory
 *   routes of every built file; the page's path; the paths that are the bench's own (its page and
 *   entry chunk), not a pipeline's download
 */
export async function buildBenchPage(html) {
  const { build } = await import('vite');
  const source = join(ROOT, 'tests', 'bench', 'browser-bench.html');
  const out = await build({
    configFile: false,
    root: ROOT,
    base: BUILT_BASE,
    logLevel: 'error', // its warnings are the Node-only imports (node:fs) that the browser never takes
    plugins: [{
      name: 'aumotion-bench-page',
      // The page's text as the bench serves it, but no import map: the build resolves packages.
      transformIndexHtml: { order: 'pre', handler: () => html.replace(/<script type="importmap">[^<]*<\/script>\n?/, '') },
    }],
    publicDir: false,
    build: { write: false, target: 'es2022', assetsInlineLimit: 0, rollupOptions: { input: source } },
  });
  const outputs = (Array.isArray(out) ? out : [out]).flatMap((o) => o.output);
  const routes = {};
  for (const o of outputs) routes[BUILT_BASE + o.fileName] = Buffer.from(o.type === 'chunk' ? o.code : o.source);
  const page = BUILT_BASE + relative(ROOT, source).split('\\').join('/');
  if (!routes[page]) throw new Error(`vite build made no ${page}`);
  const entry = outputs.filter((o) => o.type === 'chunk' && o.isEntry).map((o) => BUILT_BASE + o.fileName);
  return { routes, page, scaffold: new Set([page, ...entry]) };
}
