// Time per level of one parameter (Tapus 2008 Fig. 6-9), the patient's stated preference marked.

import { binIndex, valueText } from "../parameters.js";
import { CROSS, GRID, PALETTE, draw, wrap } from "./plotly.js";

/** Per cent of the time in each of the parameter's histogram bins, from {bin key: seconds}. */
export function shares(seconds, parameter) {
  const total = Object.values(seconds).reduce((a, b) => a + b, 0);
  return parameter.bins.map((b) => (total > 0 ? (100 * (seconds[b.key] || 0)) / total : 0));
}

/**
 * Where the bars stand and the x axis under them: a level's bar over its name, a continuous
 * value's bins on an axis of the value itself, whose round ticks plotly spaces to the chart's
 * width (six to twelve bin names side by side do not fit a third of a page).
 */
function barsAxis(parameter, labels) {
  if (parameter.kind !== "continuous") {
    const places = labels.map((_, k) => k + 1);
    const axis = {
      automargin: true, // long labels on a narrow chart turn on their own rather than overlap
      tickvals: places,
      ticktext: labels.map((label) => wrap(label, 12)),
      range: [0.5, places.length + 0.5],
    };
    return { x: places, width: null, axis };
  }
  const bins = parameter.bins;
  const x = bins.map((b) => (b.low + b.high) / 2);
  const low = bins[0].low;
  const high = bins[bins.length - 1].high;
  const axis = {
    range: [low, high],
    tickangle: 0,
    // The labels stand clear of a cross on an empty bar, which sits on the axis.
    ticks: "outside",
    ticklen: 9,
    tickcolor: "#ffffff",
    ticksuffix: parameter.unit ? ` ${parameter.unit}` : "",
    showgrid: false,
    zeroline: false,
  };
  return { x, width: bins.map((b) => (b.high - b.low) * 0.65), axis };
}

/**
 * Time per level of one parameter as bars (Tapus 2008 Fig. 6-9); with the patient's stated
 * preference, a cross on the preferred level's bar.
 */
export function levelHistogram(el, parameter, seconds, preferred) {
  const pct = shares(seconds, parameter);
  const labels = parameter.bins.map((b) => b.label);
  const bars = barsAxis(parameter, labels);
  const stated = preferred === null || preferred === undefined ? null : binIndex(parameter, preferred);
  const percent = (v) => `${Math.round(v)}%`;
  const data = [
    {
      type: "bar",
      name: "time at level",
      x: bars.x,
      y: pct,
      ...(bars.width ? { width: bars.width } : {}),
      customdata: labels,
      // The preferred level's share is written above its cross instead, so they do not overlap.
      text: pct.map((v, k) => (k === stated ? "" : percent(v))),
      textposition: "outside",
      cliponaxis: false,
      marker: { color: labels.map((_, k) => PALETTE[k % PALETTE.length]) },
      hovertemplate: "%{customdata}: %{y:.0f}% of the time<extra></extra>",
    },
  ];
  if (stated !== null) {
    data.push({
      type: "scatter",
      mode: "markers+text",
      name: "Stated preference",
      x: [bars.x[stated]],
      y: [pct[stated]],
      text: [percent(pct[stated])],
      textposition: "top center",
      customdata: [valueText(parameter, preferred)],
      marker: CROSS,
      cliponaxis: false,
      hovertemplate: "stated preference: %{customdata}<extra></extra>",
    });
  }
  const layout = {
    height: 250,
    margin: { l: 48, r: 12, t: 40, b: 40 },
    title: { text: parameter.title, x: 0, xanchor: "left", font: { size: 14 } },
    showlegend: false,
    yaxis: { range: [0, 118], title: { text: "% of session time" }, gridcolor: GRID, fixedrange: true, tickvals: [0, 25, 50, 75, 100] },
    xaxis: { fixedrange: true, ...bars.axis },
    bargap: 0.35,
  };
  const words = labels.map((label, k) => `${label} ${Math.round(pct[k])}%`).join(", ");
  const pref = stated !== null ? `; stated preference ${valueText(parameter, preferred)}` : "";
  return draw(el, data, layout, `${parameter.title}, time per level: ${words}${pref}.`);
}
