// "Learned against preferred" across participants (Mitsunaga 2008 Fig. 4-5): for one continuous
// parameter, each participant's acceptable interval as a band, the value they said they
// preferred as a cross, and the value the robot learned (its mean over the session's last
// quarter, Table II) as a dot, filled when it lies within the interval.

import { valueText } from "../parameters.js";
import { CROSS, GRID, PALETTE, draw } from "./plotly.js";

const BAND = "rgba(0, 122, 90, 0.22)"; // the acceptable interval, as the session charts draw it
const BAND_EDGE = "#007A5A";

/** Whether a learned value lies in the participant's acceptable interval (null: no interval). */
export function within(row) {
  if (!row.acceptable || row.learned === null || row.learned === undefined) return null;
  const [low, high] = row.acceptable;
  return row.learned >= low - 1e-9 && row.learned <= high + 1e-9;
}

/**
 * ``rows``: [{code, learned, preferred, acceptable: [low, high] | null}], one per participant.
 */
export function learnedChart(el, parameter, rows) {
  const y = rows.map((r) => r.code);
  const banded = rows.filter((r) => r.acceptable);
  const data = [
    {
      type: "bar",
      orientation: "h",
      name: "Acceptable interval",
      y: banded.map((r) => r.code),
      base: banded.map((r) => r.acceptable[0]),
      x: banded.map((r) => r.acceptable[1] - r.acceptable[0]),
      width: 0.5,
      marker: { color: BAND, line: { color: BAND_EDGE, width: 1 } },
      customdata: banded.map((r) => `${r.code} accepts ${valueText(parameter, r.acceptable[0])} to ${valueText(parameter, r.acceptable[1])}`),
      hovertemplate: "%{customdata}<extra></extra>",
    },
  ];
  const stated = rows.filter((r) => r.preferred !== null && r.preferred !== undefined);
  data.push({
    type: "scatter",
    mode: "markers",
    name: "Stated preference",
    y: stated.map((r) => r.code),
    x: stated.map((r) => r.preferred),
    marker: CROSS,
    customdata: stated.map((r) => `${r.code} prefers ${valueText(parameter, r.preferred)}`),
    hovertemplate: "%{customdata}<extra></extra>",
  });
  const learned = rows.filter((r) => r.learned !== null && r.learned !== undefined);
  data.push({
    type: "scatter",
    mode: "markers",
    name: "Learned (mean of the last quarter)",
    y: learned.map((r) => r.code),
    x: learned.map((r) => r.learned),
    // Filled inside the interval, open outside: told apart without colour.
    marker: {
      size: 12,
      color: learned.map((r) => (within(r) === false ? "#ffffff" : PALETTE[0])),
      line: { color: PALETTE[0], width: 2 },
      symbol: "circle",
    },
    customdata: learned.map((r) => `${r.code}: the robot learned ${valueText(parameter, r.learned)}${within(r) === false ? ", outside the acceptable interval" : ""}`),
    hovertemplate: "%{customdata}<extra></extra>",
  });
  const unit = parameter.unit ? ` (${parameter.unit})` : "";
  const layout = {
    height: Math.max(220, 110 + 34 * rows.length),
    margin: { l: 64, r: 16, t: 40, b: 52 },
    barmode: "overlay",
    showlegend: true,
    legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom" },
    xaxis: { range: parameter.axis.range, title: { text: `${parameter.title}${unit}` }, gridcolor: GRID, fixedrange: true, zeroline: false },
    yaxis: { categoryorder: "array", categoryarray: [...y].reverse(), type: "category", fixedrange: true, automargin: true },
  };
  const words = rows
    .map((r) => {
      const said = r.preferred !== null && r.preferred !== undefined ? `, prefers ${valueText(parameter, r.preferred)}` : "";
      const band = r.acceptable ? `, accepts ${valueText(parameter, r.acceptable[0])} to ${valueText(parameter, r.acceptable[1])}` : "";
      return `${r.code}: learned ${valueText(parameter, r.learned)}${said}${band}`;
    })
    .join("; ");
  return draw(el, data, layout, `${parameter.title}, learned against preferred per participant. ${words}.`);
}
