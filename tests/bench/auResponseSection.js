// docs/BENCHMARKS.md's "AU response (one AU at a time)", copied from models/au24.eval.json
// (models/au/evaluate.py). The bench does not measure it itself: the avatar renders take minutes of
// both cores (../shared/tools/au_response/run.sh) and the ramps need the synthetic validation set,
// so the section says which command made the numbers and when.
import { existsSync, readFileSync } from 'node:fs';
import { join } from 'node:path';
import { AU_NAMES } from '../../web/src/auNames.js';

export const EVAL_JSON = 'models/au24.eval.json';
const MAKE_IT = '`python3 models/au/evaluate.py --au-response DIR` (DIR: the `--out` of `../shared/tools/au_response/run.sh`)';
const SYSTEMS = { ours: 'ours', mediapipe: 'MediaPipe' };

/** models/au24.eval.json, or null where it has not been made. */
export function loadEval(root) {
  const path = join(root, EVAL_JSON);
  return existsSync(path) ? JSON.parse(readFileSync(path, 'utf8')) : null;
}

const num = (v, d = 2) => (v == null ? '—' : v.toFixed(d));
const measured = (section) => section && !section.skipped;

/** A table column: its header and the cell of one AU. */
function rampColumns(ramps) {
  const cell = (au) => ramps.per_au[au];
  return [
    { head: 'synthetic r', cell: (au) => (cell(au)?.flat ? 'flat' : num(cell(au)?.r)) },
    { head: 'crosstalk (AU)', cell: (au) => `${num(cell(au)?.crosstalk)} (${cell(au)?.crosstalk_au ?? '—'})` },
    { head: 'pass', cell: (au) => (cell(au)?.pass ? 'yes' : '**no**') },
  ];
}

function avatarColumns(response) {
  const cols = [];
  for (const [avatar, a] of Object.entries(response.avatars)) {
    for (const [sys, label] of Object.entries(SYSTEMS)) {
      if (!(sys in a.yes)) continue;
      cols.push({ head: `${avatar} ${label}`, cell: (au) => { const d = a.per_au[au]?.[sys]; return d ? `${d.verdict} (r ${num(d.r)})` : '—'; } });
    }
  }
  return cols;
}

function responseSummary(response) {
  const yesRule = response.criteria?.yes ?? 'r ≥ 0.5 and response ≥ 0.10';
  const L = [`Rendered ARKit avatars (\`${response.source}\`; verdict yes = ${yesRule}): AUs that respond, of 24.`, ''];
  L.push('| avatar | ours | MediaPipe |', '|---|---|---|');
  for (const [avatar, a] of Object.entries(response.avatars)) L.push(`| ${avatar} | ${a.yes.ours ?? '—'} | ${a.yes.mediapipe ?? '—'} |`);
  if (response.tracks_older_than_default_model) L.push('', `**Stale:** the tracks are older than the model \`aumotion track\` loads: rerun \`run.sh --stage track\`.`);
  return [...L, ''];
}

function rampSummary(ramps) {
  const { r_min: r, crosstalk_max: x } = ramps.bar;
  return [`Synthetic one-AU ramps (${ramps.identities} held-out identities, \`${ramps.source}\`; bar r ≥ ${r} and crosstalk ≤ ${x}): ` +
    `**${ramps.passed} of 24 pass**${ramps.failed.length ? `; not: ${ramps.failed.join(', ')}` : ''}.`, ''];
}

/** The section's markdown lines. `ev` = models/au24.eval.json (null when absent). */
export function auResponseSection(ev) {
  const L = ['## AU response (one AU at a time)', ''];
  if (!ev) return [...L, `Not measured: \`${EVAL_JSON}\` is absent. Make it with ${MAKE_IT}.`, ''];
  const { synthetic_ramps: ramps, au_response: response } = ev;
  L.push(`Copied from \`${EVAL_JSON}\`, written by \`${ev.generated_by}\` on ${ev.date} for \`${ev.model.path}\` ` +
    `(sha256 ${ev.model.sha256.slice(0, 12)}…). \`npm run bench\` does not re-measure it: after a model change rerun ${MAKE_IT}. ` +
    'Full tables and definitions: models/MODEL_CARD_au24.md.', '');
  const columns = [];
  if (measured(response)) { L.push(...responseSummary(response)); columns.push(...avatarColumns(response)); }
  else L.push(`Rendered avatars: not measured — ${response?.skipped ?? 'no au_response section'}.`, '');
  if (measured(ramps)) { L.push(...rampSummary(ramps)); columns.unshift(...rampColumns(ramps)); }
  else L.push(`Synthetic ramps: not measured — ${ramps?.skipped ?? 'no synthetic_ramps section'}.`, '');
  if (!columns.length) return L;
  L.push(`| AU | ${columns.map((c) => c.head).join(' | ')} |`, `|---|${columns.map(() => '---|').join('')}`);
  for (const au of AU_NAMES) L.push(`| ${au} | ${columns.map((c) => c.cell(au)).join(' | ')} |`);
  return [...L, ''];
}
