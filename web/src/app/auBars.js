// The page's 24 AU bars, each with its gain (a number input).
export function createAuBars(list, names, { gain, setGain }) {
  const rows = names.map((name) => {
    const li = document.createElement('li');
    li.innerHTML = `<span>${name}</span><meter min="0" max="1" value="0"></meter><input type="number" min="0" max="10" step="0.1" title="gain for ${name}" aria-label="gain for ${name}">`;
    const input = li.querySelector('input');
    input.addEventListener('change', () => {
      const g = Number(input.value);
      if (g >= 0 && g <= 10) setGain(name, g);
      else input.value = gain(name);
    });
    list.append(li);
    return { li, meter: li.querySelector('meter'), input, name };
  });
  const refreshGains = () => rows.forEach((r) => { r.input.value = gain(r.name); });
  refreshGains();
  return {
    update(aus) { for (let k = 0; k < rows.length; k++) rows[k].meter.value = aus[k]; },
    markMissing(missing) { for (const r of rows) r.li.classList.toggle('missing', missing.includes(r.name)); },
    refreshGains,
  };
}
