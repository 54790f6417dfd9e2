// The dashboard's charts, drawn with plotly.js: the study's and a patient's history here, the
// live session's in charts/ (each chart its own module).

import { binIndex, valueText } from "./parameters.js";
import { CROSS, GRID, PALETTE, draw } from "./charts/plotly.js";

export { loadPlotly, purge } from "./charts/plotly.js";
export { shares } from "./charts/histogram.js";

/**
 * Study view: one group of bars per participant (time at each level), each participant's
 * stated preference marked by a cross on its bar (Tapus 2008 Fig. 6-9 from our own data).
 */
export function studyChart(el, parameter, rows) {
  const labels = parameter.bins.map((b) => b.label);
  const levels = labels.length;
  const width = 0.8 / levels;
  const offset = (place) => (place - (levels + 1) / 2) * width;
  const place = (value) => binIndex(parameter, value) + 1;
  const x = rows.map((_, i) => i);
  const data = labels.map((label, k) => ({
    type: "bar",
    name: label,
    x: x.map((i) => i + offset(k + 1)),
    y: rows.map((r) => r.pct[k]),
    width,
    marker: { color: PALETTE[k % PALETTE.length] },
    customdata: rows.map((r) => r.code),
    hovertemplate: "%{customdata}: " + label + " %{y:.0f}%<extra></extra>",
  }));
  const stated = rows.map((r, i) => [r, i]).filter(([r]) => r.preferred);
  data.push({
    type: "scatter",
    mode: "markers",
    name: "Stated preference",
    x: stated.map(([r, i]) => i + offset(place(r.preferred))),
    y: stated.map(([r]) => r.pct[place(r.preferred) - 1]),
    marker: CROSS,
    cliponaxis: false,
    customdata: stated.map(([r]) => `${r.code} prefers ${valueText(parameter, r.preferred)}`),
    hovertemplate: "%{customdata}<extra></extra>",
  });
  const layout = {
    height: 340,
    margin: { l: 56, r: 12, t: 16, b: 72 },
    barmode: "overlay",
    legend: { orientation: "h", x: 0, y: -0.12, yanchor: "top" },
    xaxis: {
      tickvals: x,
      ticktext: rows.map((r) => r.code),
      range: [-0.6, rows.length - 0.4],
      fixedrange: true,
    },
    yaxis: { range: [0, 105], title: { text: "% of session time" }, gridcolor: GRID, fixedrange: true },
  };
  const words = rows
    .map((r) => `${r.code}: most time at ${labels[r.pct.indexOf(Math.max(...r.pct))]}${r.preferred ? `, prefers ${valueText(parameter, r.preferred)}` : ""}`)
    .join("; ");
  return draw(el, data, layout, `${parameter.title}, time per level per participant. ${words}.`);
}

/**
 * A patient's finished sessions over time: exercises in each, and where the robot ended each
 * time. ``spaces`` gives the parameters (titles, labels) of the latest session's protocol.
 */
export function historyChart(el, sessions, space) {
  const ran = sessions.filter((s) => s.ended).slice().reverse();
  const categories = ran.map((s) => `S${s.id}<br>${new Date(s.started_at || s.created_at).toLocaleDateString()}`);
  const n = space.length;
  const gap = 0.07;
  const exerciseShare = 0.3;
  const rowShare = n ? (1 - exerciseShare - gap * n) / n : 0;
  const data = [
    {
      type: "bar",
      name: "exercises",
      x: categories,
      y: ran.map((s) => s.exercise_total),
      marker: { color: PALETTE[0] },
      text: ran.map((s) => String(s.exercise_total)),
      textposition: "auto",
      hovertemplate: "%{y} exercises<extra></extra>",
      yaxis: "y",
    },
  ];
  const layout = {
    height: 190 + 85 * n,
    margin: { l: 20, r: 12, t: 30, b: 48 },
    showlegend: false,
    xaxis: { type: "category", anchor: "y", fixedrange: true, automargin: true },
    yaxis: {
      domain: [0, exerciseShare],
      title: { text: "exercises" },
      rangemode: "tozero",
      gridcolor: GRID,
      fixedrange: true,
      automargin: true,
    },
    annotations: [],
  };
  space.forEach((param, i) => {
    const axis = i + 2;
    const lo = exerciseShare + gap + (n - 1 - i) * (rowShare + gap);
    const ended = ran.map((s) => s.behaviour.find((p) => p.name === param.name) || {});
    layout[`yaxis${axis}`] = {
      domain: [lo, lo + rowShare],
      range: param.axis.range,
      tickvals: param.axis.ticks.map((t) => t.value),
      ticktext: param.axis.ticks.map((t) => t.label),
      fixedrange: true,
      gridcolor: GRID,
      anchor: "x",
      automargin: true,
    };
    layout.annotations.push({
      text: `<b>${param.title}</b> at the end`,
      xref: "paper",
      yref: `y${axis} domain`,
      x: 0,
      y: 1.02,
      xanchor: "left",
      yanchor: "bottom",
      showarrow: false,
      font: { size: 12 },
    });
    data.push({
      type: "scatter",
      mode: "lines+markers",
      x: categories,
      y: ended.map((p) => p.level ?? p.value ?? null),
      customdata: ended.map((p) => p.label ?? ""),
      marker: { size: 11, color: PALETTE[(i + 2) % PALETTE.length] },
      line: { color: PALETTE[(i + 2) % PALETTE.length], dash: "dot" },
      hovertemplate: "%{customdata}<extra></extra>",
      yaxis: `y${axis}`,
    });
  });
  const summary = ran
    .map((s) => `session ${s.id}: ${s.exercise_total} exercises, ended at ${s.behaviour.map((p) => p.label).join(", ")}`)
    .join("; ");
  return draw(el, data, layout, `Finished sessions over time: ${summary}.`);
}
