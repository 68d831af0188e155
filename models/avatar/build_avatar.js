#!/usr/bin/env node
// Builds the default avatar, public/avatars/aumotion-head.glb, from the MakeHuman base mesh and the
// "Face Units" ARKit targets shipped in the anny 0.6.2 wheel (both CC0 1.0). See README.md here.
//
//   node models/avatar/build_avatar.js            # (re)writes public/avatars/aumotion-head.glb
//   node models/avatar/build_avatar.js --check    # rebuilds into a temp file; exit 1 unless identical
//   node models/avatar/build_avatar.js --out x.glb
//
// Needs the wheel in .cache/anny/ (fetched with `python3 -m pip download` when missing; its sha256
// is pinned below). Everything else is in node_modules. The build is deterministic: no clock, no
// randomness, no zlib deflate (the skin texture is a JPEG from the pure-JS jpeg-js encoder).
//
// What it does:
// 1. Reads base.obj (hm08 base mesh, decimetres, +y up, facing +z) and the 28 of the 52 Face Units
//    .target files it needs (lines `vertex dx dy dz`, indexing base.obj's vertices) out of the wheel.
// 2. Cuts the body mesh along one closed edge loop at the bottom of the neck (a clean boundary: a
//    loop of the quad topology, lower at the front than at the back) and keeps the head side;
//    closes the neck with a flat cap. Keeps teeth, tongue and eyelashes (MakeHuman helper meshes);
//    replaces the low-poly eye helpers by UV spheres with a sclera, iris and pupil in vertex colours.
// 3. Makes our 24 AU targets: one anny target each, or Left + Right summed for our unsided AUs.
//    Morph target normals are the difference of smooth normals recomputed on the deformed mesh.
// 4. Bakes a skin texture in MakeHuman's UV layout: a skin tone, redder lips and a dark-red mouth
//    interior (MakeHuman's CC0 lips / inside-mouth / eyelids masks from the wheel), drawn brows.
// 5. Writes metres, node tree AumotionAvatar > Head (origin = the joint-neck cube's centre) >
//    Face (skin, teeth, tongue, eyelashes; 24 targets) + EyeLeft / EyeRight (origin = eye centre),
//    then dedup, prune, weld, and meshopt (reorder + KHR_mesh_quantization + EXT_meshopt_compression).
import { createHash } from 'node:crypto';
import { execFileSync } from 'node:child_process';
import { existsSync, mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { dirname, join, relative } from 'node:path';
import { fileURLToPath } from 'node:url';
import { inflateRawSync } from 'node:zlib';
import { Document, Logger, NodeIO } from '@gltf-transform/core';
import { ALL_EXTENSIONS } from '@gltf-transform/extensions';
import { dedup, meshopt, prune, weld } from '@gltf-transform/functions';
import { MeshoptDecoder, MeshoptEncoder } from 'meshoptimizer';
import jpeg from 'jpeg-js';
import { ARKIT_SPLIT_AUS, AU_NAMES, arkitShapesOf } from '../../web/src/auNames.js';

const ROOT = join(dirname(fileURLToPath(import.meta.url)), '..', '..');
const OUTPUT = join(ROOT, 'public', 'avatars', 'aumotion-head.glb');
const CACHE = join(ROOT, '.cache', 'anny');
const ANNY_VERSION = '0.6.2';
const WHEEL = `anny-${ANNY_VERSION}-py3-none-any.whl`;
const WHEEL_SHA256 = 'bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2';
export const DATA = 'anny/data/';

// Our 24 AU ids (web/src/auNames.js) are the target names; an unsided AU sums anny's Left + Right
// (ARKIT_SPLIT_AUS).

const DM = 0.1; // MakeHuman decimetres -> metres
const CUT_LOOP_START = 1522; // base.obj vertex on the front midline of the edge loop at the base of the neck (y = 5.48 dm)
const CUT_LOOP_LENGTH = 42;
const TEXTURE_SIZE = 1024;

// Colours, sRGB 0..255.
const SKIN = [224, 173, 144];
const SKIN_BLUSH = [214, 140, 124];
const LIPS = [184, 100, 96];
const MOUTH = [122, 46, 52];
const BROW = [74, 52, 38];
const SCLERA = [236, 232, 226];
const SCLERA_BACK = [196, 150, 146];
const IRIS_INNER = [142, 104, 62];
const IRIS_OUTER = [92, 64, 38];
const LIMBUS = [40, 28, 20];
const PUPIL = [6, 6, 8];
const TEETH = [232, 226, 206];
const TONGUE = [150, 62, 70];
const LASHES = [28, 20, 16];

// ---------------------------------------------------------------------------------------------
// The wheel: fetch, verify, read entries (a minimal zip reader: stored and deflated entries).

export function ensureWheel() {
  const path = join(CACHE, WHEEL);
  if (!existsSync(path)) {
    mkdirSync(CACHE, { recursive: true });
    const args = ['-m', 'pip', 'download', '--no-deps', '--only-binary=:all:', `anny==${ANNY_VERSION}`, '-d', CACHE];
    console.error(`build_avatar: ${relative(ROOT, path)} is missing; running python3 ${args.join(' ')}`);
    try {
      execFileSync('python3', args, { stdio: ['ignore', 'inherit', 'inherit'] });
    } catch (err) {
      throw new Error(`could not download the anny wheel (${err.message}); put ${WHEEL} into ${relative(ROOT, CACHE)}/ by hand`);
    }
    if (!existsSync(path)) throw new Error(`pip did not write ${relative(ROOT, path)}`);
  }
  const bytes = readFileSync(path);
  const sha = createHash('sha256').update(bytes).digest('hex');
  if (sha !== WHEEL_SHA256) throw new Error(`${relative(ROOT, path)}: sha256 ${sha}, expected ${WHEEL_SHA256}`);
  return bytes;
}

export function openZip(buf) {
  let eocd = -1;
  for (let i = buf.length - 22; i >= Math.max(0, buf.length - 22 - 65535); i--) {
    if (buf.readUInt32LE(i) === 0x06054b50) { eocd = i; break; }
  }
  if (eocd < 0) throw new Error('wheel: no zip end-of-central-directory record');
  const count = buf.readUInt16LE(eocd + 10);
  let p = buf.readUInt32LE(eocd + 16);
  const entries = new Map();
  for (let k = 0; k < count; k++) {
    if (buf.readUInt32LE(p) !== 0x02014b50) throw new Error('wheel: bad central directory');
    const method = buf.readUInt16LE(p + 10);
    const compSize = buf.readUInt32LE(p + 20);
    const size = buf.readUInt32LE(p + 24);
    const nameLen = buf.readUInt16LE(p + 28), extraLen = buf.readUInt16LE(p + 30), commentLen = buf.readUInt16LE(p + 32);
    const local = buf.readUInt32LE(p + 42);
    const name = buf.toString('utf8', p + 46, p + 46 + nameLen);
    entries.set(name, { method, compSize, size, local });
    p += 46 + nameLen + extraLen + commentLen;
  }
  return {
    has: (name) => entries.has(name),
    names: () => [...entries.keys()],
    read(name) {
      const e = entries.get(name);
      if (!e) throw new Error(`wheel: no ${name}`);
      if (buf.readUInt32LE(e.local) !== 0x04034b50) throw new Error(`wheel: bad local header for ${name}`);
      const start = e.local + 30 + buf.readUInt16LE(e.local + 26) + buf.readUInt16LE(e.local + 28);
      const raw = buf.subarray(start, start + e.compSize);
      const out = e.method === 0 ? Buffer.from(raw) : e.method === 8 ? inflateRawSync(raw) : null;
      if (!out) throw new Error(`wheel: ${name} uses zip method ${e.method}`);
      if (out.length !== e.size) throw new Error(`wheel: ${name} inflated to ${out.length} bytes, expected ${e.size}`);
      return out;
    },
  };
}

// ---------------------------------------------------------------------------------------------
// MakeHuman formats.

function parseObj(text) {
  const v = [], vt = [], faces = [];
  let group = null;
  for (const line of text.split('\n')) {
    const p = line.trim().split(/\s+/);
    if (p[0] === 'v') v.push(+p[1], +p[2], +p[3]);
    else if (p[0] === 'vt') vt.push(+p[1], +p[2]);
    else if (p[0] === 'g') group = p[1];
    else if (p[0] === 'f') {
      const corners = p.slice(1).map((c) => c.split('/').map((x) => parseInt(x, 10) - 1));
      faces.push({ group, v: corners.map((c) => c[0]), t: corners.map((c) => c[1]) });
    }
  }
  return { positions: Float64Array.from(v), uvs: Float64Array.from(vt), faces, vertexCount: v.length / 3 };
}

/** A .target file as a sparse map vertex -> [dx, dy, dz] (decimetres). */
export function parseTarget(text, vertexCount, name) {
  const map = new Map();
  for (const line of text.split('\n')) {
    const s = line.trim();
    if (!s || s.startsWith('#')) continue;
    const p = s.split(/\s+/);
    if (p.length !== 4) throw new Error(`${name}: bad line "${s}"`);
    const i = parseInt(p[0], 10);
    if (!(i >= 0 && i < vertexCount)) throw new Error(`${name}: vertex ${i} out of range`);
    map.set(i, [+p[1], +p[2], +p[3]]);
  }
  return map;
}

// ---------------------------------------------------------------------------------------------
// Small vector helpers (arrays of 3 numbers; positions in flat Float64Arrays).

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const norm = (a) => Math.sqrt(dot(a, a));
const at = (arr, i) => [arr[3 * i], arr[3 * i + 1], arr[3 * i + 2]];
const clamp01 = (x) => (x < 0 ? 0 : x > 1 ? 1 : x);
const smoothstep = (e0, e1, x) => { const t = clamp01((x - e0) / (e1 - e0)); return t * t * (3 - 2 * t); };
const mix = (a, b, t) => [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t];
const srgbToLinear = (c) => { const x = c / 255; return x <= 0.04045 ? x / 12.92 : ((x + 0.055) / 1.055) ** 2.4; };

function centroid(positions, indices) {
  const c = [0, 0, 0];
  for (const i of indices) { c[0] += positions[3 * i]; c[1] += positions[3 * i + 1]; c[2] += positions[3 * i + 2]; }
  return c.map((x) => x / indices.length);
}

/** Smooth per-vertex normals of quads/triangles over `positions` (area-weighted), for the listed vertices. */
function smoothNormals(positions, faces, vertexCount) {
  const n = new Float64Array(3 * vertexCount);
  for (const f of faces) {
    const p = f.map((i) => at(positions, i));
    // quad: the cross product of the diagonals (twice the area, well defined for non-planar quads)
    const fn = f.length === 4 ? cross(sub(p[2], p[0]), sub(p[3], p[1])) : cross(sub(p[1], p[0]), sub(p[2], p[0]));
    for (const i of f) { n[3 * i] += fn[0]; n[3 * i + 1] += fn[1]; n[3 * i + 2] += fn[2]; }
  }
  for (let i = 0; i < vertexCount; i++) {
    const l = Math.hypot(n[3 * i], n[3 * i + 1], n[3 * i + 2]);
    if (l > 0) { n[3 * i] /= l; n[3 * i + 1] /= l; n[3 * i + 2] /= l; }
  }
  return n;
}

// ---------------------------------------------------------------------------------------------
// The head: cut the body along the neck loop.

function edgeKey(a, b) { return a < b ? a * 65536 + b : b * 65536 + a; }

function cutHead(obj) {
  const body = obj.faces.filter((f) => f.group === 'body');
  const neighbours = new Map(), edgeFaces = new Map();
  body.forEach((f, fi) => {
    for (let k = 0; k < f.v.length; k++) {
      const a = f.v[k], b = f.v[(k + 1) % f.v.length];
      if (!neighbours.has(a)) neighbours.set(a, new Set());
      if (!neighbours.has(b)) neighbours.set(b, new Set());
      neighbours.get(a).add(b); neighbours.get(b).add(a);
      const key = edgeKey(a, b);
      if (!edgeFaces.has(key)) edgeFaces.set(key, []);
      edgeFaces.get(key).push(fi);
    }
  });
  // Walk the edge loop: at each valence-4 vertex continue along the edge that shares no face with
  // the incoming one.
  const P = obj.positions;
  const start = CUT_LOOP_START;
  const first = [...neighbours.get(start)].filter((j) => P[3 * j] > P[3 * start])
    .sort((i, j) => (Math.abs(P[3 * j + 1] - P[3 * start + 1]) - Math.abs(P[3 * i + 1] - P[3 * start + 1])) || i - j).pop();
  const loop = [start, first];
  for (;;) {
    const a = loop[loop.length - 2], b = loop[loop.length - 1];
    const nb = neighbours.get(b);
    if (nb.size !== 4) throw new Error(`neck loop: vertex ${b} has valence ${nb.size}`);
    const excluded = new Set([a]);
    for (const fi of edgeFaces.get(edgeKey(a, b))) for (const v of body[fi].v) if (nb.has(v)) excluded.add(v);
    const rest = [...nb].filter((v) => !excluded.has(v));
    if (rest.length !== 1) throw new Error(`neck loop: ambiguous continuation at ${b}`);
    if (rest[0] === start) break;
    loop.push(rest[0]);
    if (loop.length > 1000) throw new Error('neck loop does not close');
  }
  if (loop.length !== CUT_LOOP_LENGTH) throw new Error(`neck loop has ${loop.length} vertices, expected ${CUT_LOOP_LENGTH}`);
  const loopEdges = new Set(loop.map((v, k) => edgeKey(v, loop[(k + 1) % loop.length])));

  // Flood-fill the faces from the top of the head without crossing the loop.
  let top = 0;
  for (const f of body) for (const v of f.v) if (P[3 * v + 1] > P[3 * top + 1]) top = v;
  const seed = body.findIndex((f) => f.v.includes(top));
  const kept = new Uint8Array(body.length);
  const stack = [seed];
  kept[seed] = 1;
  while (stack.length) {
    const f = body[stack.pop()];
    for (let k = 0; k < f.v.length; k++) {
      const key = edgeKey(f.v[k], f.v[(k + 1) % f.v.length]);
      if (loopEdges.has(key)) continue;
      for (const g of edgeFaces.get(key)) if (!kept[g]) { kept[g] = 1; stack.push(g); }
    }
  }
  const faces = body.filter((_, i) => kept[i]);
  const keptVerts = new Set(faces.flatMap((f) => f.v));
  const loopSet = new Set(loop);
  let minY = Infinity;
  for (const v of keptVerts) minY = Math.min(minY, P[3 * v + 1]);
  const loopMinY = Math.min(...loop.map((v) => P[3 * v + 1]));
  if (faces.length < 3000 || faces.length > 6000 || minY < loopMinY) {
    throw new Error(`neck cut: ${faces.length} faces kept, lowest y ${minY}`);
  }
  // Orient the loop like the kept faces' boundary edges (so the cap can be wound the other way).
  const f0 = faces.find((f) => f.v.includes(loop[0]) && f.v.includes(loop[1]));
  const k0 = f0.v.indexOf(loop[0]);
  const forward = f0.v[(k0 + 1) % f0.v.length] === loop[1];
  if (!forward) loop.reverse();
  return { faces, loop, loopSet, keptVerts };
}

// ---------------------------------------------------------------------------------------------
// Targets.

function buildAuDeltas(targets, obj, groups) {
  const P = obj.positions;
  // Which side does each anny ...Left target move? (ARKit: the subject's own left = +x here.)
  const sideReport = [];
  const sideOf = (map) => {
    let plus = 0, minus = 0;
    for (const [i, d] of map) {
      const m = norm(d), x = P[3 * i];
      if (x > 0.02) plus += m; else if (x < -0.02) minus += m;
    }
    return { plus: plus / (plus + minus), minus: minus / (plus + minus) };
  };
  // jawLeft / jawRight shift the whole jaw: their side is the direction of the motion (mean dx).
  const shiftOf = (map) => {
    let sx = 0, ax = 0;
    for (const d of map.values()) { sx += d[0]; ax += Math.abs(d[0]); }
    return sx / ax;
  };
  const swap = new Set();
  for (const name of Object.keys(targets)) {
    if (!name.endsWith('Left')) continue;
    const base = name.slice(0, -4), right = targets[base + 'Right'];
    let okL, okR, badL, badR;
    if (base === 'jaw' || base === 'mouth') {
      const l = shiftOf(targets[name]), r = shiftOf(right);
      sideReport.push(`${name} moves +x (mean dx/|dx| ${l.toFixed(2)}), ${base}Right ${r.toFixed(2)}`);
      okL = l > 0.5; okR = r < -0.5; badL = l < -0.5; badR = r > 0.5;
    } else {
      const l = sideOf(targets[name]), r = sideOf(right);
      sideReport.push(`${name} ${(100 * l.plus).toFixed(0)}% on +x, ${base}Right ${(100 * r.minus).toFixed(0)}% on -x`);
      okL = l.plus > 0.55; okR = r.minus > 0.55; badL = l.minus > 0.55; badR = r.plus > 0.55;
    }
    if (badL && badR) swap.add(base);
    else if (!(okL && okR)) throw new Error(`${name} / ${base}Right: side unclear`);
  }
  const file = (name) => {
    const base = name.replace(/(Left|Right)$/, '');
    if (!swap.has(base)) return name;
    return name.endsWith('Left') ? base + 'Right' : base + 'Left';
  };
  const aus = AU_NAMES.map((au) => {
    const sources = arkitShapesOf(au);
    const sum = new Map();
    for (const s of sources) {
      for (const [i, d] of targets[file(s)]) {
        const acc = sum.get(i) ?? [0, 0, 0];
        sum.set(i, [acc[0] + d[0], acc[1] + d[1], acc[2] + d[2]]);
      }
    }
    return { name: au, sources: sources.map(file), deltas: sum };
  });
  // Where do they reach? (Reported; the build fails if a target moves a vertex that is dropped.)
  for (const au of aus) {
    for (const [i, d] of au.deltas) {
      if (norm(d) === 0) continue;
      if (!groups.keptAll.has(i)) throw new Error(`${au.name} moves base vertex ${i}, which the head does not keep`);
      if (groups.eyes.has(i)) throw new Error(`${au.name} moves the eye helper (vertex ${i})`);
    }
  }
  return { aus, sideReport, swapped: [...swap] };
}

// ---------------------------------------------------------------------------------------------
// The skin texture (MakeHuman UV layout), baked from a colour function of 3D position and UV.

function decodeMask(bytes) {
  const img = jpeg.decode(bytes, { useTArray: true, formatAsRGBA: true });
  const g = new Float32Array(img.width * img.height);
  for (let i = 0; i < g.length; i++) g[i] = img.data[4 * i] / 255;
  return { w: img.width, h: img.height, g };
}

function sampleMask(m, u, v) {
  const x = Math.min(m.w - 1.001, Math.max(0, u * m.w - 0.5)), y = Math.min(m.h - 1.001, Math.max(0, v * m.h - 0.5));
  const x0 = Math.floor(x), y0 = Math.floor(y), fx = x - x0, fy = y - y0;
  const i = y0 * m.w + x0;
  return (m.g[i] * (1 - fx) + m.g[i + 1] * fx) * (1 - fy) + (m.g[i + m.w] * (1 - fx) + m.g[i + m.w + 1] * fx) * fy;
}

/** Brow coverage 0..1 at a base-mesh position (decimetres): a tapered arc over each eye. */
function browAmount(p, eyes) {
  if (p[2] < 0.95) return 0;
  const X = Math.abs(p[0]), eye = eyes[p[0] >= 0 ? 0 : 1];
  const t = (X - 0.11) / (0.56 - 0.11); // 0 at the inner end (the brow's head), 1 at the tail
  if (t < -0.2 || t > 1.2) return 0;
  // the arch: lowest at the head, highest 60 % of the way out, the tail coming down a little
  const peak = 0.6;
  const u = t < peak ? (peak - t) / peak : (t - peak) / (1 - peak);
  const yc = eye[1] + 0.29 - (t < peak ? 0.06 : 0.05) * u * u;
  const half = 0.05 - 0.03 * clamp01(t) ** 1.3; // half-height: 5 mm at the head, 2 mm at the tail
  const d = p[1] - yc;
  const across = 1 - smoothstep(half * (d < 0 ? 0.55 : 0.4), half, Math.abs(d)); // crisper underneath
  const ends = smoothstep(-0.12, 0.06, t) * (1 - smoothstep(0.9, 1.06, t));
  const head = 0.7 + 0.3 * smoothstep(0, 0.3, t); // the head is a little lighter than the body of the brow
  return across * ends * head;
}

function skinColour(p, u, v, masks, eyes) {
  let c = SKIN;
  // a faint blush on the cheeks and the nose tip
  for (const s of [1, -1]) {
    const dx = p[0] - s * 0.43, dy = p[1] - 6.95;
    c = mix(c, SKIN_BLUSH, 0.28 * Math.exp(-(dx * dx + dy * dy) / (2 * 0.13 * 0.13)) * smoothstep(1.0, 1.3, p[2]));
  }
  const dn = Math.hypot(p[0], p[1] - 6.98);
  c = mix(c, SKIN_BLUSH, 0.18 * Math.exp(-(dn * dn) / (2 * 0.08 * 0.08)) * smoothstep(1.6, 1.8, p[2]));
  c = mix(c, [c[0] * 0.9, c[1] * 0.82, c[2] * 0.82], 0.8 * sampleMask(masks.eyelids, u, v));
  c = mix(c, LIPS, 0.9 * sampleMask(masks.lips, u, v));
  const mouth = sampleMask(masks.mouth, u, v);
  if (mouth > 0) {
    // darker the deeper it is behind the lips (z ~ 1.5 dm at the lips, ~0.6 at the back)
    const depth = smoothstep(1.45, 0.8, p[2]);
    c = mix(c, mix(MOUTH, [MOUTH[0] * 0.45, MOUTH[1] * 0.4, MOUTH[2] * 0.4], depth), mouth);
  }
  c = mix(c, BROW, 0.92 * browAmount(p, eyes));
  return c;
}

function bakeSkinTexture(obj, faces, masks, eyes) {
  const S = TEXTURE_SIZE;
  const rgb = new Float32Array(S * S * 3);
  const filled = new Uint8Array(S * S);
  const P = obj.positions, T = obj.uvs;
  for (const f of faces) {
    for (const tri of f.v.length === 4 ? [[0, 1, 2], [0, 2, 3]] : [[0, 1, 2]]) {
      const uv = tri.map((k) => [T[2 * f.t[k]] * S, (1 - T[2 * f.t[k] + 1]) * S]);
      const pos = tri.map((k) => at(P, f.v[k]));
      const area = (uv[1][0] - uv[0][0]) * (uv[2][1] - uv[0][1]) - (uv[2][0] - uv[0][0]) * (uv[1][1] - uv[0][1]);
      if (Math.abs(area) < 1e-12) continue;
      const x0 = Math.max(0, Math.floor(Math.min(uv[0][0], uv[1][0], uv[2][0]))), x1 = Math.min(S - 1, Math.ceil(Math.max(uv[0][0], uv[1][0], uv[2][0])));
      const y0 = Math.max(0, Math.floor(Math.min(uv[0][1], uv[1][1], uv[2][1]))), y1 = Math.min(S - 1, Math.ceil(Math.max(uv[0][1], uv[1][1], uv[2][1])));
      for (let y = y0; y <= y1; y++) {
        for (let x = x0; x <= x1; x++) {
          const px = x + 0.5, py = y + 0.5;
          const w1 = ((px - uv[0][0]) * (uv[2][1] - uv[0][1]) - (uv[2][0] - uv[0][0]) * (py - uv[0][1])) / area;
          const w2 = ((uv[1][0] - uv[0][0]) * (py - uv[0][1]) - (px - uv[0][0]) * (uv[1][1] - uv[0][1])) / area;
          const w0 = 1 - w1 - w2;
          if (w0 < -1e-6 || w1 < -1e-6 || w2 < -1e-6) continue;
          const p = [0, 1, 2].map((j) => w0 * pos[0][j] + w1 * pos[1][j] + w2 * pos[2][j]);
          const c = skinColour(p, px / S, py / S, masks, eyes);
          const o = y * S + x;
          rgb[3 * o] = c[0]; rgb[3 * o + 1] = c[1]; rgb[3 * o + 2] = c[2];
          filled[o] = 1;
        }
      }
    }
  }
  // Dilate the islands a few texels (no dark seams from mipmaps / bilinear filtering), then fill.
  for (let pass = 0; pass < 6; pass++) {
    const add = [];
    for (let y = 0; y < S; y++) {
      for (let x = 0; x < S; x++) {
        const o = y * S + x;
        if (filled[o]) continue;
        let n = 0, r = 0, g = 0, b = 0;
        for (const [dx, dy] of [[1, 0], [-1, 0], [0, 1], [0, -1]]) {
          const xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= S || yy >= S) continue;
          const q = yy * S + xx;
          if (filled[q] === 1) { n++; r += rgb[3 * q]; g += rgb[3 * q + 1]; b += rgb[3 * q + 2]; }
        }
        if (n) add.push(o, r / n, g / n, b / n);
      }
    }
    for (let k = 0; k < add.length; k += 4) {
      const o = add[k];
      rgb[3 * o] = add[k + 1]; rgb[3 * o + 1] = add[k + 2]; rgb[3 * o + 2] = add[k + 3];
      filled[o] = 2;
    }
    for (let o = 0; o < S * S; o++) if (filled[o] === 2) filled[o] = 1;
  }
  const data = new Uint8Array(S * S * 4);
  for (let o = 0; o < S * S; o++) {
    const c = filled[o] ? [rgb[3 * o], rgb[3 * o + 1], rgb[3 * o + 2]] : SKIN;
    data[4 * o] = Math.round(c[0]); data[4 * o + 1] = Math.round(c[1]); data[4 * o + 2] = Math.round(c[2]); data[4 * o + 3] = 255;
  }
  return jpeg.encode({ data, width: S, height: S }, 90).data;
}

// ---------------------------------------------------------------------------------------------
// Eyes: a UV sphere (pole = +z, the gaze) with rings at the pupil and iris edges for sharp colour
// boundaries in vertex colours.

function eyeSphere(radius) {
  const deg = Math.PI / 180;
  // [polar angle from the front, sRGB colour]; pairs of close rings make the edges crisp
  const rings = [
    [0, PUPIL], [5, PUPIL], [8.6, PUPIL], [9.6, IRIS_INNER], [14, IRIS_INNER], [19, mix(IRIS_INNER, IRIS_OUTER, 0.6)],
    [24, IRIS_OUTER], [26.2, LIMBUS], [27.6, LIMBUS], [29, SCLERA], [36, SCLERA], [48, SCLERA], [62, SCLERA],
    [78, SCLERA], [95, mix(SCLERA, SCLERA_BACK, 0.35)], [115, mix(SCLERA, SCLERA_BACK, 0.7)], [140, SCLERA_BACK],
    [160, SCLERA_BACK], [180, SCLERA_BACK],
  ];
  const SEG = 48;
  const positions = [], normals = [], colours = [], index = [];
  const ringStart = [];
  for (const [theta, colour] of rings) {
    ringStart.push(positions.length / 3);
    const st = Math.sin(theta * deg), ct = Math.cos(theta * deg);
    const count = theta === 0 || theta === 180 ? 1 : SEG;
    for (let k = 0; k < count; k++) {
      const phi = (2 * Math.PI * k) / SEG;
      const n = count === 1 ? [0, 0, ct] : [st * Math.cos(phi), st * Math.sin(phi), ct];
      positions.push(n[0] * radius, n[1] * radius, n[2] * radius);
      normals.push(...n);
      colours.push(srgbToLinear(colour[0]), srgbToLinear(colour[1]), srgbToLinear(colour[2]), 1);
    }
  }
  for (let r = 0; r + 1 < rings.length; r++) {
    const a = ringStart[r], b = ringStart[r + 1];
    const aPole = rings[r][0] === 0, bPole = rings[r + 1][0] === 180;
    for (let k = 0; k < SEG; k++) {
      const k1 = (k + 1) % SEG;
      // counter-clockwise seen from outside (normals point out)
      if (aPole) index.push(a, b + k, b + k1);
      else if (bPole) index.push(a + k, b, a + k1);
      else index.push(a + k, b + k, b + k1, a + k, b + k1, a + k1);
    }
  }
  return { positions: Float32Array.from(positions), normals: Float32Array.from(normals), colours: Float32Array.from(colours), index: Uint16Array.from(index) };
}

// ---------------------------------------------------------------------------------------------
// Eyelashes: MakeHuman's helper strips run from the lid margin (near the eye) outwards. Opaque they
// read as thick eyeliner; as a vertex-alpha fade from root to tip they read as a soft lash line.

function lashAlpha(obj, src, eyes) {
  const groupOf = new Map();
  for (const f of obj.faces) if (/^helper-[lr]-eyelashes-[12]$/.test(f.group)) for (const v of f.v) groupOf.set(v, f.group);
  const P = obj.positions;
  const dist = src.map((v) => norm(sub(at(P, v), eyes[P[3 * v] >= 0 ? 0 : 1])));
  const range = new Map();
  src.forEach((v, i) => {
    const g = groupOf.get(v), r = range.get(g) ?? [Infinity, -Infinity];
    range.set(g, [Math.min(r[0], dist[i]), Math.max(r[1], dist[i])]);
  });
  const out = new Float32Array(4 * src.length);
  src.forEach((v, i) => {
    const g = groupOf.get(v), [lo, hi] = range.get(g);
    const t = (dist[i] - lo) / (hi - lo);
    const upper = g.endsWith('-2'); // -2 = upper lid, -1 = lower lid
    out.set([1, 1, 1, (upper ? 1 : 0.55) * (1 - smoothstep(0, upper ? 0.6 : 0.5, t))], 4 * i);
  });
  return out;
}

/** The default avatar's targets: our 24 AU ids from the Face Units (both sides read for the side check). */
function auTargetSet({ zip, obj, keptAll, eyes }) {
  const targets = {};
  const needed = new Set();
  for (const au of AU_NAMES) {
    const base = au.replace(/(Left|Right)$/, '');
    if (base !== au || ARKIT_SPLIT_AUS.has(au)) needed.add(base + 'Left').add(base + 'Right'); // both sides, for the side check
    else needed.add(au);
  }
  for (const name of [...needed].sort()) targets[name] = readFaceUnit(zip, obj, name);
  const { aus, sideReport, swapped } = buildAuDeltas(targets, obj, { keptAll, eyes });
  return { targets: aus, sideReport, swapped };
}

/** One Face Units ARKit target of the wheel (base-mesh vertex -> delta, decimetres). */
export function readFaceUnit(zip, obj, name) {
  return parseTarget(zip.read(`${DATA}faceunits01/targets/faceunits/${name}.target`).toString('utf8'), obj.vertexCount, name);
}

// ---------------------------------------------------------------------------------------------
// One primitive's arrays from a list of base-mesh quads, relative to `origin` (decimetres).

function buildPart(obj, faces, { withUv, origin, aus }) {
  const P = obj.positions, T = obj.uvs;
  const keyToIndex = new Map();
  const src = [], uvs = [];
  const corner = (v, t) => {
    const key = withUv ? `${v}/${t}` : `${v}`;
    let i = keyToIndex.get(key);
    if (i === undefined) {
      i = src.length; keyToIndex.set(key, i); src.push(v);
      if (withUv) uvs.push(T[2 * t], 1 - T[2 * t + 1]);
    }
    return i;
  };
  const index = [];
  for (const f of faces) {
    const c = f.v.map((v, k) => corner(v, f.t[k]));
    index.push(c[0], c[1], c[2]);
    if (c.length === 4) index.push(c[0], c[2], c[3]);
  }
  // Normals on the part's own faces, per base vertex (shared across UV seams).
  const partFaces = faces.map((f) => f.v);
  const srcSet = new Set(src);
  const baseN = smoothNormals(P, partFaces, obj.vertexCount);
  const n = src.length;
  const position = new Float32Array(3 * n), normal = new Float32Array(3 * n);
  for (let i = 0; i < src.length; i++) {
    for (let j = 0; j < 3; j++) {
      position[3 * i + j] = (P[3 * src[i] + j] - origin[j]) * DM;
      normal[3 * i + j] = baseN[3 * src[i] + j];
    }
  }
  // Targets: position deltas in metres; normal deltas from normals recomputed on the deformed part.
  const targets = aus.map((au) => {
    const dp = new Float32Array(3 * n), dn = new Float32Array(3 * n);
    if ([...au.deltas.keys()].some((i) => srcSet.has(i))) {
      const Q = Float64Array.from(P);
      for (const [i, d] of au.deltas) { Q[3 * i] += d[0]; Q[3 * i + 1] += d[1]; Q[3 * i + 2] += d[2]; }
      const defN = smoothNormals(Q, partFaces, obj.vertexCount);
      for (let i = 0; i < src.length; i++) {
        const d = au.deltas.get(src[i]);
        for (let j = 0; j < 3; j++) {
          if (d) dp[3 * i + j] = d[j] * DM;
          dn[3 * i + j] = defN[3 * src[i] + j] - baseN[3 * src[i] + j];
        }
      }
    }
    return { position: dp, normal: dn };
  });
  return { position, normal, uv: withUv ? Float32Array.from(uvs) : null, index: Uint32Array.from(index), targets, src };
}

// ---------------------------------------------------------------------------------------------

/**
 * Builds the head. `targetSet` makes its morph targets ({ targets: [{ name, deltas }], extras? });
 * the default is our 24 AUs. Exported for models/au/synth/build_synth_head.js.
 */
export async function build({ targetSet = auTargetSet } = {}) {
  const zip = openZip(ensureWheel());
  const obj = parseObj(zip.read(DATA + 'mpfb2/3dobjs/base.obj').toString('utf8'));
  if (obj.vertexCount !== 19158) throw new Error(`base.obj has ${obj.vertexCount} vertices, expected 19158`);
  const P = obj.positions;
  const groupVerts = (name) => new Set(obj.faces.filter((f) => f.group === name).flatMap((f) => f.v));
  const cubeCentre = (name) => centroid(P, [...groupVerts(name)]);

  const neck = cubeCentre('joint-neck'); // the Head pivot
  const eyeL = cubeCentre('joint-l-eye'), eyeR = cubeCentre('joint-r-eye');
  if (!(eyeL[0] > 0 && eyeR[0] < 0)) throw new Error('joint-l-eye is expected on +x (the figure\'s own left)');
  const eyeHelper = [...groupVerts('helper-l-eye')];
  const eyeRadius = eyeHelper.reduce((s, i) => s + norm(sub(at(P, i), eyeL)), 0) / eyeHelper.length;

  const head = cutHead(obj);
  const partFaces = {
    teeth: obj.faces.filter((f) => f.group === 'helper-upper-teeth' || f.group === 'helper-lower-teeth'),
    tongue: obj.faces.filter((f) => f.group === 'helper-tongue'),
    lashes: obj.faces.filter((f) => /^helper-[lr]-eyelashes-[12]$/.test(f.group)),
  };
  const keptAll = new Set(head.keptVerts);
  for (const fs of Object.values(partFaces)) for (const f of fs) for (const v of f.v) keptAll.add(v);
  const eyes = new Set([...groupVerts('helper-l-eye'), ...groupVerts('helper-r-eye')]);

  // Targets: our 24 AUs, or another set (the synthetic training heads, models/au/synth/).
  const eyeHelpers = { left: [...groupVerts('helper-l-eye')], right: [...groupVerts('helper-r-eye')] };
  const made = targetSet({ zip, obj, keptAll, eyes, eyeHelpers });
  const aus = made.targets;

  // The neck cap: the loop's vertices again (own flat normal), fanned around their centre.
  const loopPos = head.loop.map((i) => at(P, i));
  const capCentre = centroid(P, head.loop);
  let capNormal = [0, 0, 0];
  for (let k = 0; k < loopPos.length; k++) {
    const a = sub(loopPos[k], capCentre), b = sub(loopPos[(k + 1) % loopPos.length], capCentre);
    const c = cross(b, a); // the cap runs against the loop's orientation
    capNormal = [capNormal[0] + c[0], capNormal[1] + c[1], capNormal[2] + c[2]];
  }
  capNormal = capNormal.map((x) => x / norm(capNormal));
  if (capNormal[1] > -0.5) throw new Error(`neck cap normal ${capNormal} does not point down`);
  // every cap vertex samples one texel of the neck (plain skin)
  const capFace = head.faces.find((f) => f.v.includes(head.loop[0]));
  const capT = capFace.t[capFace.v.indexOf(head.loop[0])];
  const capUv = [obj.uvs[2 * capT], 1 - obj.uvs[2 * capT + 1]];

  const skin = buildPart(obj, head.faces, { withUv: true, origin: neck, aus });
  // append the cap to the skin primitive
  {
    const L = head.loop.length, base = skin.position.length / 3;
    const n = base + L + 1;
    const grow = (arr, size) => { const out = new Float32Array(size); out.set(arr); return out; };
    skin.position = grow(skin.position, 3 * n); skin.normal = grow(skin.normal, 3 * n); skin.uv = grow(skin.uv, 2 * n);
    const capVerts = [...head.loop, -1];
    capVerts.forEach((v, k) => {
      const p = v >= 0 ? at(P, v) : capCentre;
      for (let j = 0; j < 3; j++) { skin.position[3 * (base + k) + j] = (p[j] - neck[j]) * DM; skin.normal[3 * (base + k) + j] = capNormal[j]; }
      skin.uv[2 * (base + k)] = capUv[0]; skin.uv[2 * (base + k) + 1] = capUv[1];
    });
    const index = Array.from(skin.index);
    for (let k = 0; k < L; k++) index.push(base + (k + 1) % L, base + k, base + L);
    skin.index = Uint32Array.from(index);
    skin.targets = skin.targets.map((t, ti) => {
      const dp = grow(t.position, 3 * n), dn = grow(t.normal, 3 * n);
      capVerts.forEach((v, k) => {
        const d = v >= 0 ? aus[ti].deltas.get(v) : null;
        if (d) for (let j = 0; j < 3; j++) dp[3 * (base + k) + j] = d[j] * DM;
      });
      return { position: dp, normal: dn };
    });
  }
  const teeth = buildPart(obj, partFaces.teeth, { withUv: false, origin: neck, aus });
  const tongue = buildPart(obj, partFaces.tongue, { withUv: false, origin: neck, aus });
  const lashes = buildPart(obj, partFaces.lashes, { withUv: false, origin: neck, aus });
  lashes.colour = lashAlpha(obj, lashes.src, [eyeL, eyeR]);

  // Skin texture.
  const masks = {
    lips: decodeMask(zip.read(DATA + 'mpfb2/textures/mpfb_lips.jpg')),
    mouth: decodeMask(zip.read(DATA + 'mpfb2/textures/mpfb_inside-mouth.jpg')),
    eyelids: decodeMask(zip.read(DATA + 'mpfb2/textures/mpfb_eyelids.jpg')),
  };
  const skinJpeg = bakeSkinTexture(obj, head.faces, masks, [eyeL, eyeR]);

  // ---- glTF document
  const doc = new Document().setLogger(new Logger(Logger.Verbosity.WARN));
  doc.createBuffer();
  const root = doc.getRoot();
  root.getAsset().generator = 'aumotion build_avatar.js';
  root.getAsset().copyright = 'Mesh: MakeHuman hm08 base mesh (Data Collection AB, Joel Palmius, Jonas Hauquier; CC0 1.0). '
    + 'Expression targets: Face Units asset pack by Mika Suominen (CC0 1.0). Both as shipped in anny 0.6.2 (NAVER Corp., Apache-2.0 code). '
    + 'Changes by the aumotion authors: CC0 1.0. See public/avatars/LICENSE.md.';

  const acc = (type, array, normalized = false) => doc.createAccessor().setType(type).setArray(array).setNormalized(normalized);
  const material = (name, colour, roughness, extra = {}) => {
    const m = doc.createMaterial(name).setMetallicFactor(0).setRoughnessFactor(roughness);
    m.setBaseColorFactor([...colour.map(srgbToLinear), 1]);
    if (extra.doubleSided) m.setDoubleSided(true);
    return m;
  };
  const skinTexture = doc.createTexture('skin').setImage(new Uint8Array(skinJpeg)).setMimeType('image/jpeg');
  const mSkin = doc.createMaterial('skin').setMetallicFactor(0).setRoughnessFactor(0.62).setBaseColorTexture(skinTexture);
  const mTeeth = material('teeth', TEETH, 0.35);
  const mTongue = material('tongue', TONGUE, 0.45);
  const mLashes = material('eyelashes', LASHES, 0.8, { doubleSided: true }).setAlphaMode('BLEND');
  const mEye = doc.createMaterial('eye').setMetallicFactor(0).setRoughnessFactor(0.12).setBaseColorFactor([1, 1, 1, 1]);

  const targetNames = aus.map((au) => au.name);
  const faceMesh = doc.createMesh('Face').setWeights(new Array(targetNames.length).fill(0)).setExtras({ targetNames });
  for (const [part, mat] of [[skin, mSkin], [teeth, mTeeth], [tongue, mTongue], [lashes, mLashes]]) {
    const prim = doc.createPrimitive().setMaterial(mat)
      .setAttribute('POSITION', acc('VEC3', part.position))
      .setAttribute('NORMAL', acc('VEC3', part.normal))
      .setIndices(acc('SCALAR', part.index))
      .setExtras({ targetNames });
    if (part.uv) prim.setAttribute('TEXCOORD_0', acc('VEC2', part.uv));
    if (part.colour) prim.setAttribute('COLOR_0', acc('VEC4', part.colour));
    part.targets.forEach((t, k) => {
      prim.addTarget(doc.createPrimitiveTarget(targetNames[k])
        .setAttribute('POSITION', acc('VEC3', t.position))
        .setAttribute('NORMAL', acc('VEC3', t.normal)));
    });
    faceMesh.addPrimitive(prim);
  }

  const eye = eyeSphere(eyeRadius * DM);
  const eyeMesh = doc.createMesh('Eye').addPrimitive(doc.createPrimitive().setMaterial(mEye)
    .setAttribute('POSITION', acc('VEC3', eye.positions))
    .setAttribute('NORMAL', acc('VEC3', eye.normals))
    .setAttribute('COLOR_0', acc('VEC4', eye.colours))
    .setIndices(acc('SCALAR', eye.index)));

  const rel = (p) => [(p[0] - neck[0]) * DM, (p[1] - neck[1]) * DM, (p[2] - neck[2]) * DM];
  const headNode = doc.createNode('Head').setTranslation(neck.map((x) => x * DM))
    .addChild(doc.createNode('Face').setMesh(faceMesh))
    .addChild(doc.createNode('EyeLeft').setTranslation(rel(eyeL)).setMesh(eyeMesh))
    .addChild(doc.createNode('EyeRight').setTranslation(rel(eyeR)).setMesh(eyeMesh));
  const avatar = doc.createNode('AumotionAvatar').addChild(headNode).setExtras({
    aumotion: {
      auNames: [...AU_NAMES],
      ...(made.extras ? { targets: made.extras } : {}),
      source: `anny ${ANNY_VERSION} (MakeHuman CC0)`,
      units: 'metres; +y up; facing +z; own left = +x',
      headPivot: 'Head origin = centre of MakeHuman joint-neck',
    },
  });
  root.setDefaultScene(doc.createScene('aumotion-head').addChild(avatar));

  await MeshoptEncoder.ready;
  await doc.transform(
    dedup(),
    prune({ keepAttributes: true }),
    weld(),
    meshopt({ encoder: MeshoptEncoder, level: 'high', quantizePosition: 16, quantizeNormal: 10, quantizeTexcoord: 14, quantizeColor: 8 }),
  );
  const io = new NodeIO().registerExtensions(ALL_EXTENSIONS).registerDependencies({ 'meshopt.encoder': MeshoptEncoder });
  const glb = await io.writeBinary(doc);
  return {
    glb, aus, sideReport: made.sideReport, swapped: made.swapped,
    stats: {
      skinVertices: skin.position.length / 3, skinTriangles: skin.index.length / 3,
      teeth: teeth.position.length / 3, tongue: tongue.position.length / 3, lashes: lashes.position.length / 3,
      eyeVertices: eye.positions.length / 3, eyeRadiusMm: eyeRadius * 100, textureBytes: skinJpeg.length,
    },
  };
}

/** Reads the glb back and compares every target with the float deltas it came from. */
async function verify(glb, aus) {
  await MeshoptDecoder.ready;
  const io = new NodeIO().registerExtensions(ALL_EXTENSIONS).registerDependencies({ 'meshopt.decoder': MeshoptDecoder });
  const doc = await io.readBinary(glb);
  const faceNode = doc.getRoot().listNodes().find((n) => n.getMesh()?.getName() === 'Face');
  const m = faceNode.getWorldMatrix();
  const scale = Math.hypot(m[0], m[1], m[2]);
  const worst = [];
  for (const [k, au] of aus.entries()) {
    let maxSrc = 0;
    for (const d of au.deltas.values()) maxSrc = Math.max(maxSrc, norm(d) * DM);
    let maxOut = 0;
    for (const prim of faceNode.getMesh().listPrimitives()) {
      const a = prim.listTargets()[k].getAttribute('POSITION');
      const el = [0, 0, 0];
      for (let i = 0; i < a.getCount(); i++) { a.getElement(i, el); maxOut = Math.max(maxOut, norm(el) * scale); }
    }
    worst.push({ au: au.name, maxMm: maxSrc * 1000, relErr: Math.abs(maxOut - maxSrc) / maxSrc });
  }
  // int16 normalized positions and target deltas: one step of the grid, in metres
  return { worst, stepM: scale / 32767 };
}

async function main() {
  const args = process.argv.slice(2);
  const check = args.includes('--check');
  const outArg = args.indexOf('--out');
  if (args.some((a, i) => a !== '--check' && a !== '--out' && args[i - 1] !== '--out') || (outArg >= 0 && !args[outArg + 1])) {
    console.error('usage: node models/avatar/build_avatar.js [--check | --out file.glb]');
    process.exit(2);
  }
  const { glb, aus, sideReport, swapped, stats } = await build();
  if (check) {
    const dir = mkdtempSync(join(tmpdir(), 'aumotion-avatar-'));
    const tmp = join(dir, 'aumotion-head.glb');
    writeFileSync(tmp, glb);
    const committed = existsSync(OUTPUT) ? readFileSync(OUTPUT) : null;
    const same = committed && Buffer.compare(committed, readFileSync(tmp)) === 0;
    rmSync(dir, { recursive: true, force: true });
    if (!same) {
      console.error(`build_avatar --check: the rebuilt glb (${glb.length} bytes) differs from ${relative(ROOT, OUTPUT)} (${committed ? committed.length + ' bytes' : 'missing'})`);
      process.exit(1);
    }
    console.log(`build_avatar --check: ${relative(ROOT, OUTPUT)} is up to date (${glb.length} bytes)`);
    return;
  }
  const out = outArg >= 0 ? args[outArg + 1] : OUTPUT;
  mkdirSync(dirname(out), { recursive: true });
  writeFileSync(out, glb);
  const { worst: report, stepM } = await verify(glb, aus);
  console.log(`wrote ${relative(process.cwd(), out)}: ${glb.length} bytes`);
  console.log(JSON.stringify(stats));
  console.log('sides: ' + sideReport.join('; ') + (swapped.length ? `; swapped: ${swapped.join(', ')}` : '; none swapped'));
  let smallest = Infinity;
  for (const au of aus) for (const d of au.deltas.values()) { const m = Math.max(...d.map(Math.abs)); if (m > 0) smallest = Math.min(smallest, m * DM); }
  console.log(`position/target quantization step ${(stepM * 1e6).toFixed(1)} um; smallest non-zero target component ${(smallest * 1e6).toFixed(0)} um`);
  for (const r of report) console.log(`  ${r.au.padEnd(18)} max ${r.maxMm.toFixed(2).padStart(6)} mm  quantization error of the max ${(100 * r.relErr).toFixed(3)}%`);
}

if (process.argv[1] && fileURLToPath(import.meta.url) === process.argv[1]) {
  main().catch((err) => { console.error(`build_avatar: ${err.stack ?? err}`); process.exit(1); });
}
