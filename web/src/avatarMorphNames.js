// One name table from our 24 AU ids to the morph targets of any avatar.
//
// Avatars name their ARKit shapes in several dialects: our ids (`mouthUpperUp`), Apple's
// (`mouthUpperUpLeft` + `mouthUpperUpRight` for the AUs we keep unsided), Face Cap's `_L`/`_R`
// suffixes, VRoid "perfect sync" capitalisation (`EyeBlinkLeft`), and exporter prefixes
// (`blendShape1.eyeBlinkLeft`, `Face|jawOpen`). Names are compared in one canonical form, so the
// rig and the glTF exporter bind exactly the same targets.
import { ARKIT_SPLIT_AUS, AU_NAMES } from './auNames.js';

/** Canonical form: the last path segment, lower case, letters and digits, `_l`/`.L`/`L` -> `left`. */
export function canonicalMorphName(name) {
  const sided = String(name).replace(/\.([LRlr])$/, '_$1'); // Blender's `eyeBlink.L` is a side, not a path
  const leaf = sided.split(/[.|:/]/).pop();
  // `_L`, `-r`, ` Left` after a separator; a bare capital `L`/`R` only right after a lower-case letter
  // (`eyeBlinkL`), so that `mouthPucker` keeps its `r`.
  const side = /[_\-\s](l|r|left|right)$/i.exec(leaf) ?? /(?<=[a-z])(L|R)$/.exec(leaf);
  const base = (side ? leaf.slice(0, side.index + (side[0].length - side[1].length)) : leaf).toLowerCase().replace(/[^a-z0-9]/g, '');
  if (!side) return base;
  return base + (side[1].toLowerCase().startsWith('l') ? 'left' : 'right');
}

/** The canonical names that can carry one AU id, best first (each an array of names to set together). */
export function morphCandidates(auId) {
  const own = [canonicalMorphName(auId)];
  if (!ARKIT_SPLIT_AUS.has(auId)) return [own]; // the split pair gets the AU's value on both
  const lc = canonicalMorphName(auId);
  return [own, [lc + 'left', lc + 'right']];
}

/**
 * Resolves every AU id against one mesh's morph-target names.
 * @param {string[]} targetNames the mesh's morph-target names, by target index
 * @returns {number[][]} for each AU (AU_NAMES order) the target indices it drives ([] = none)
 */
export function resolveMorphTargets(targetNames) {
  const byCanonical = new Map();
  targetNames.forEach((name, index) => {
    const key = canonicalMorphName(name);
    if (!byCanonical.has(key)) byCanonical.set(key, index); // the first of duplicate names wins
  });
  return AU_NAMES.map((id) => {
    for (const group of morphCandidates(id)) {
      const indices = group.map((n) => byCanonical.get(n));
      if (indices.every((i) => i !== undefined)) return indices;
    }
    return [];
  });
}

/** For mirror mode: the AU index that swaps with each AU (Left <-> Right; unsided AUs map to themselves). */
export const MIRRORED_AU = AU_NAMES.map((id, k) => {
  const twin = id.endsWith('Left') ? id.slice(0, -4) + 'Right' : id.endsWith('Right') ? id.slice(0, -5) + 'Left' : id;
  const j = AU_NAMES.indexOf(twin);
  return j < 0 ? k : j;
});

/**
 * How well a node name fits "the node that carries the head pose": 2 = a head bone/node
 * (`Head`, `mixamorig:Head`, `head_jnt`), 1 = a neck, 0 = neither. Tips (`HeadTop_End`, `head_end`)
 * and head-mounted props are 0. The rig and the exporter both pick the best-ranked, shallowest node.
 */
export function headNodeRank(name) {
  const leaf = String(name ?? '').split(/[.|:/]/).pop().toLowerCase();
  if (/(top|end|tip|nub|hair|hat|eye|jaw|teeth|tongue|lash|brow)/.test(leaf)) return 0;
  if (/head/.test(leaf)) return 2;
  if (/neck/.test(leaf)) return 1;
  return 0;
}
