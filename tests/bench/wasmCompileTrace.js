// Where a cold page's WebAssembly compile time goes, read from a Chromium trace (CDP Tracing).
// V8 compiles a function lazily, on the page's thread, the first time it is called (Liftoff), and
// recompiles the functions that run long in the background with its optimising compiler (dynamic
// tiering), on the same cores as the page. The bench sums both up to the first frame's result, the
// page's `performance.mark(FIRST_FRAME_MARK)`.
//
//   const tracing = await startWasmTrace(page);   // before page.goto
//   ...                                            // the load, up to the mark
//   const compile = await tracing.stop();          // { lazyMs, lazyCount, largest, topTierMs, ... }

/** The mark the bench page sets when the first frame's result is out. */
export const FIRST_FRAME_MARK = 'bench-first-frame';

const CATEGORIES = ['v8.wasm', 'blink.user_timing'];

/** @param {import('playwright-core').Page} page */
export async function startWasmTrace(page) {
  const cdp = await page.context().newCDPSession(page);
  const events = [];
  cdp.on('Tracing.dataCollected', (d) => events.push(...d.value));
  const complete = new Promise((resolve) => cdp.once('Tracing.tracingComplete', resolve));
  await cdp.send('Tracing.start', { traceConfig: { includedCategories: CATEGORIES } });
  return {
    async stop() {
      await cdp.send('Tracing.end');
      await complete;
      await cdp.detach();
      return summarise(events);
    },
  };
}

/** Compile time per kind until the first-frame mark (ms); null without the mark. */
export function summarise(events) {
  const mark = events.find((e) => e.name === FIRST_FRAME_MARK);
  if (!mark) return null;
  const main = `${mark.pid}:${mark.tid}`;
  const before = events.filter((e) => e.ph === 'X' && e.ts < mark.ts && e.cat.includes('v8.wasm'));
  const sum = (list) => list.reduce((s, e) => s + e.dur / 1000, 0);
  const lazy = before.filter((e) => e.name === 'wasm.CompileLazy' && `${e.pid}:${e.tid}` === main);
  const largest = lazy.reduce((a, e) => (!a || e.dur > a.dur ? e : a), null);
  // Top-tier units nest inside ExecuteCompilationUnits: count the TopTierCompilation spans alone.
  const topTier = before.filter((e) => e.name === 'wasm.TopTierCompilation');
  return {
    lazyMs: sum(lazy), lazyCount: lazy.length,
    largest: largest ? { ms: largest.dur / 1000, func: largest.args?.func_index ?? null } : null,
    topTierMs: sum(topTier), topTierThreads: new Set(topTier.map((e) => `${e.pid}:${e.tid}`)).size,
  };
}
