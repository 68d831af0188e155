// mulberry32: a small seeded generator, uniform in [0, 1). One module for Node (render_synth.js
// draws every sample's spec with it) and the render page (its skin variants and backgrounds), so a
// seed means the same everywhere.
export function rng(seed) {
  return () => {
    seed |= 0; seed = (seed + 0x6D2B79F5) | 0;
    let t = Math.imul(seed ^ (seed >>> 15), 1 | seed);
    t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}
