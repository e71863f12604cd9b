// Checks every plot of the page as a reader sees it, after the fonts have loaded: a title,
// both axes with a line, tick labels and a label, drawn data inside the plot area, a legend,
// and no text outside the figure or tick labels on top of each other. Returns one entry per
// plot with the problems found, and facts about the page.
function checkPlots() {
  const box = (el) => el.getBBox();
  const visible = (el) => { const b = box(el); return b.width > 0 && b.height > 0; };
  const overlap = (a, b) =>
    a.x < b.x + b.width && b.x < a.x + a.width && a.y < b.y + b.height && b.y < a.y + a.height;
  const plots = [...document.querySelectorAll('svg.plot')].map((svg) => {
    const problems = [];
    const vb = svg.viewBox.baseVal;
    const title = svg.querySelector('text.title');
    if (!title || !title.textContent.trim() || !visible(title)) problems.push('no visible title');
    for (const name of ['x', 'y']) {
      const axis = svg.querySelector(`g.axis.${name}`);
      if (!axis) { problems.push(`no ${name} axis`); continue; }
      if (!axis.querySelector('line.axis-line')) problems.push(`${name} axis has no line`);
      const ticks = [...axis.querySelectorAll('text.tick-label')].filter(visible);
      if (ticks.length < 2) problems.push(`${name} axis has ${ticks.length} tick labels`);
      const boxes = ticks.map(box);
      for (let i = 1; i < boxes.length; i++)
        for (let j = 0; j < i; j++)
          if (overlap(boxes[i], boxes[j])) problems.push(`${name} tick labels overlap`);
      const label = axis.querySelector('text.axis-label');
      if (!label || !/\(.+\)/.test(label.textContent) || !visible(label))
        problems.push(`${name} axis has no visible label with a unit`);
    }
    const clip = svg.querySelector('clipPath rect');
    const area = clip ? box(clip) : { x: 0, y: 0, width: vb.width, height: vb.height };
    const drawn = [...svg.querySelectorAll('g.data g.series:not(.reference) :is(path, circle)')]
      .filter((el) => { const b = box(el); return (b.width > 0 || b.height > 0) && overlap(b, area); });
    if (drawn.length === 0) problems.push('no data drawn inside the plot area');
    // Step labels (Fig. 4b), rotated or not, must not touch one another.
    const markers = [...svg.querySelectorAll('text.marker-label')].map((t) => t.getBoundingClientRect());
    for (let i = 1; i < markers.length; i++)
      for (let j = 0; j < i; j++)
        if (overlap({ x: markers[i].left, y: markers[i].top, width: markers[i].width, height: markers[i].height },
                    { x: markers[j].left, y: markers[j].top, width: markers[j].width, height: markers[j].height }))
          problems.push(`step labels "${svg.querySelectorAll('text.marker-label')[i].textContent}" and "${svg.querySelectorAll('text.marker-label')[j].textContent}" overlap`);
    const legend = [...svg.querySelectorAll('g.legend text.legend-label')].filter(visible);
    if (legend.length === 0) problems.push('no legend');
    for (const t of svg.querySelectorAll('text')) {
      // getBBox is in user units; rotated labels are checked through their screen box.
      const r = t.getBoundingClientRect(), s = svg.getBoundingClientRect();
      if (r.left < s.left - 1 || r.right > s.right + 1 || r.top < s.top - 1 || r.bottom > s.bottom + 1)
        problems.push(`text "${t.textContent}" leaves the figure`);
    }
    return { id: svg.id, problems, drawn: drawn.length, legend: legend.length };
  });
  const fontLoaded = [...document.fonts].some((f) => f.family.replace(/"/g, '') === 'rfog-sans' && f.status === 'loaded');
  const fetched = performance.getEntriesByType('resource').map((e) => e.name).filter((n) => !n.startsWith('data:'));
  return { plots, fontLoaded, fetched };
}
