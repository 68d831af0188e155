// AU curves of a processed video on a canvas: pick AUs with checkboxes; frames without a face are
// grey bands; a cursor follows playback.
const COLORS = ['#3a6ff7', '#e8554e', '#2fa36b', '#a855f7', '#f59e0b', '#0ea5e9', '#db2777', '#65a30d'];
const DEFAULT_CURVES = ['jawOpen', 'eyeBlinkLeft', 'mouthSmileLeft', 'browOuterUpLeft'];

export function createTimeline(canvas, picker, names) {
  const ctx = canvas.getContext('2d');
  const chosen = new Set(DEFAULT_CURVES);
  let curves = null, cursorAt = -1;
  for (const name of names) {
    const label = document.createElement('label');
    label.innerHTML = `<input type="checkbox" value="${name}"${chosen.has(name) ? ' checked' : ''}> ${name}`;
    label.querySelector('input').addEventListener('change', (e) => {
      if (e.target.checked) chosen.add(name); else chosen.delete(name);
      draw();
    });
    picker.append(label);
  }

  function draw() {
    const w = canvas.width, h = canvas.height;
    ctx.clearRect(0, 0, w, h);
    if (!curves) return;
    const n = curves.face.length, x = (i) => (i / Math.max(1, n - 1)) * w;
    ctx.fillStyle = '#e3e6ea';
    for (let i = 0; i < n; i++) {
      if (curves.face[i]) continue;
      let j = i;
      while (j + 1 < n && !curves.face[j + 1]) j++; // one band per run of frames without a face
      ctx.fillRect(x(i), 0, Math.max(1, x(j + 1) - x(i)), h);
      i = j;
    }
    [...chosen].forEach((name, c) => {
      const k = names.indexOf(name);
      ctx.strokeStyle = COLORS[c % COLORS.length];
      ctx.beginPath();
      for (let i = 0; i < n; i++) {
        const y = h - 4 - curves.aus[i * names.length + k] * (h - 8);
        if (i) ctx.lineTo(x(i), y); else ctx.moveTo(x(i), y);
      }
      ctx.stroke();
      ctx.fillStyle = ctx.strokeStyle;
      ctx.fillText(name, 6, 14 + 13 * c);
    });
    if (cursorAt >= 0) {
      ctx.fillStyle = '#1d232b';
      ctx.fillRect(x(cursorAt), 0, 1, h);
    }
  }

  return {
    show(c) { curves = c; cursorAt = -1; draw(); },
    cursor(i) { if (i !== cursorAt) { cursorAt = i; draw(); } },
  };
}
