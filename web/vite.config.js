import { defineConfig } from 'vite';
import { fileURLToPath } from 'node:url';

// Cross-origin isolation (COOP/COEP) lets onnxruntime-web use threads (SharedArrayBuffer).
// A static host must send the same two headers for threads; without them the app still works,
// single-threaded.
const isolation = {
  'Cross-Origin-Opener-Policy': 'same-origin',
  'Cross-Origin-Embedder-Policy': 'require-corp',
};

export default defineConfig({
  root: fileURLToPath(new URL('.', import.meta.url)),
  publicDir: fileURLToPath(new URL('../public', import.meta.url)),
  server: { headers: isolation, fs: { allow: ['..'] } },
  preview: { headers: isolation },
  optimizeDeps: { exclude: ['onnxruntime-web'] },
  build: { outDir: fileURLToPath(new URL('../dist', import.meta.url)), emptyOutDir: true, target: 'es2022' },
});
