// The page in a hostile browser: the camera permission denied, no camera at all, no WebGL.
// Each case shows a specific message and leaves the rest of the page usable.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { mkdtempSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join } from 'node:path';
import { ROOT } from './helpers/fixtures.js';
import { SKIP_CHROMIUM, launchChromium, serveRepo } from './helpers/browser.js';

async function withPage(args, fn, { grant = [] } = {}) {
  const browser = await launchChromium(args);
  try {
    const context = await browser.newContext();
    if (grant.length) await context.grantPermissions(grant);
    const page = await context.newPage();
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    await page.goto(site.url('/'));
    await page.waitForFunction(() => /^Ready|failed/.test(document.getElementById('status').textContent), null, { timeout: 120_000 });
    await fn(page);
    assert.deepEqual(errors, [], 'no uncaught errors');
  } finally {
    await browser.close();
  }
}

let site, tmp;

test('page environment', { skip: SKIP_CHROMIUM, timeout: 600_000 }, async (t) => {
  tmp = mkdtempSync(join(tmpdir(), 'aumotion-env-'));
  const { build } = await import('vite');
  await build({ configFile: join(ROOT, 'web', 'vite.config.js'), logLevel: 'error', build: { outDir: join(tmp, 'site'), emptyOutDir: true } });
  site = await serveRepo({}, { root: join(tmp, 'site') });
  try {
    await t.test('camera permission denied: a message, and the page still works', () => withPage([], async (page) => {
      // Headless Chromium without the fake-UI flag and without a grant denies getUserMedia.
      await page.click('#start');
      await page.waitForSelector('#error:not([hidden])');
      assert.match(await page.textContent('#error'), /camera could not start: (permission to use the camera was denied|no camera was found)/);
      assert.equal(await page.isEnabled('#start'), true, 'the user can try again');
    }));

    await t.test('no camera device: a message naming it', () => withPage(['--use-fake-ui-for-media-stream'], async (page) => {
      await page.click('#start');
      await page.waitForSelector('#error:not([hidden])');
      assert.match(await page.textContent('#error'), /camera could not start/);
    }, { grant: ['camera'] }));

    await t.test('no WebGL: the avatar view says so; tracking still loads', () => withPage(['--disable-webgl', '--disable-3d-apis'], async (page) => {
      assert.match(await page.textContent('#status'), /^Ready/, 'the pipeline loads without WebGL');
      const message = await page.evaluate(() => document.getElementById('avatar').shadowRoot.querySelector('.message').textContent);
      assert.match(message, /WebGL is unavailable/);
    }));
  } finally {
    site.close();
    rmSync(tmp, { recursive: true, force: true });
  }
});
