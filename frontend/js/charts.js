// The dashboard's charts, drawn with plotly.js (served by the app at /vendor/plotly.min.js).

import { binIndex, valueText } from "./parameters.js";

// Okabe-Ito colours: told apart by people with colour-vision deficiencies.
export const PALETTE = ["#0072B2", "#E69F00", "#009E73", "#D55E00", "#56B4E9", "#CC79A7", "#F0E442"];
const TRIAL_FILL = "rgba(230, 159, 0, 0.16)";
const INK = "#1f2937";
const GRID = "#e5e7eb";
const CROSS = { symbol: "x", size: 17, color: "#111827", line: { color: "#ffffff", width: 1.5 } };
const CONFIG = { displayModeBar: false, responsive: true };
const FONT = { family: "system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif", size: 13, color: INK };

let loading = null;

/** plotly.js (3.5 MB), loaded the first time a page draws a chart rather than on every page. */
export function loadPlotly() {
  if (window.Plotly) return Promise.resolve(window.Plotly);
  if (!loading) {
    loading = new Promise((resolve, reject) => {
      const script = document.createElement("script");
      script.src = "/vendor/plotly.min.js";
      script.onload = () => resolve(window.Plotly);
      script.onerror = () => {
        loading = null;
        script.remove();
        reject(new Error("The chart library (/vendor/plotly.min.js) did not load; reload the page to try again."));
      };
      document.head.append(script);
    });
  }
  return loading;
}

/** Forget a chart (when its page closes). */
export function purge(el) {
  if (window.Plotly) window.Plotly.purge(el);
}

async function draw(el, data, layout, summary) {
  el.setAttribute("role", "img");
  el.setAttribute("aria-label", summary);
  const Plotly = await loadPlotly();
  if (!el.isConnected) return null; // the page moved on while plotly.js loaded
  return Plotly.react(el, data, { font: FONT, paper_bgcolor: "#ffffff", plot_bgcolor: "#ffffff", ...layout }, CONFIG);
}

const minutes = (seconds) => seconds / 60;

/** A label broken into lines of about ``width`` characters (plotly breaks lines at <br>). */
export function wrap(label, width) {
  const lines = [];
  let line = "";
  for (const word of String(label).split(/(?<=[\s-])/)) {
    if (line && (line + word).trim().length > width) {
      lines.push(line.trim());
      line = "";
    }
    line += word;
  }
  if (line.trim()) lines.push(line.trim());
  return lines.join("<br>");
}

/** Session seconds at a clock time, leaving pauses out (marks carry clock times only). */
export function activeSecondsAt(iso, startedAt, marks) {
  if (!startedAt) return 0;
  const t = Date.parse(iso);
  let paused = 0;
  let since = null;
  for (const mark of marks) {
    const m = Date.parse(mark.at);
    if (m > t) break;
    if (mark.type === "paused") since = m;
    if (mark.type === "resumed" && since !== null) {
      paused += m - since;
      since = null;
    }
  }
  if (since !== null) paused += t - since;
  return Math.max(0, (t - Date.parse(startedAt) - paused) / 1000);
}

const MARK_WORDS = {
  clinician_override: "set by hand",
  override_cleared: "back to the learner",
  learning_frozen: "learning frozen",
  learning_unfrozen: "learning unfrozen",
  note: "note",
  paused: "paused",
  resumed: "resumed",
};

/**
 * Policy evolution: each parameter's level over session time as a step line, the trial windows
 * shaded, and the exercises of every window as bars underneath (the running window paler).
 */
export function policyChart(el, timeline, session) {
  const params = timeline.parameters;
  const n = params.length;
  const gap = 0.05;
  const exerciseShare = 0.26;
  const rowShare = (1 - exerciseShare - gap * n) / n;
  const span = Math.max(timeline.session_seconds, timeline.elapsed);
  const layout = {
    height: 190 + 105 * n,
    margin: { l: 150, r: 16, t: 24, b: 96 },
    showlegend: true,
    legend: { orientation: "h", x: 0, y: -0.16, yanchor: "top" },
    hovermode: "closest",
    xaxis: {
      range: [0, minutes(span)],
      title: { text: "session time (min)" },
      gridcolor: GRID,
      zeroline: false,
      anchor: "y",
    },
    yaxis: { domain: [0, exerciseShare], title: { text: "exercises" }, gridcolor: GRID, rangemode: "tozero", fixedrange: true },
    shapes: [],
    annotations: [],
  };
  const data = [];

  // Exercises per window, coloured by whether the window was a learner's trial.
  const windows = timeline.windows;
  const bars = (list, name, color, extra = {}) => ({
    type: "bar",
    name,
    x: list.map((w) => minutes((w.start + w.end) / 2)),
    y: list.map((w) => w.exercises),
    width: list.map((w) => minutes(w.end - w.start) * 0.92),
    marker: { color },
    hovertemplate: "%{y} exercises<extra>" + name + "</extra>",
    xaxis: "x",
    yaxis: "y",
    ...extra,
  });
  data.push(bars(windows.filter((w) => w.trial), "exercises, trial window", PALETTE[0]));
  data.push(bars(windows.filter((w) => !w.trial), "exercises, holding", "#6b7280"));
  if (session && session.window && session.status !== "finished") {
    const w = session.window;
    data.push(
      bars([{ start: w.start, end: w.end, exercises: w.exercises }], "running window so far", "rgba(0, 114, 178, 0.35)"),
    );
  }

  const top = exerciseShare + gap;
  params.forEach((p, i) => {
    const axis = i + 2;
    const lo = top + (n - 1 - i) * (rowShare + gap);
    const ticks = p.axis.ticks;
    layout[`yaxis${axis}`] = {
      domain: [lo, lo + rowShare],
      range: p.axis.range,
      tickvals: ticks.map((t) => t.value),
      ticktext: ticks.map((t) => (t.label.length > 20 ? `${t.label.slice(0, 19)}…` : t.label)),
      gridcolor: GRID,
      zeroline: false,
      fixedrange: true,
      anchor: "x",
    };
    layout.annotations.push({
      text: `<b>${p.title}</b>`,
      xref: "paper",
      yref: `y${axis} domain`,
      x: 0,
      y: 1.02,
      xanchor: "left",
      yanchor: "bottom",
      showarrow: false,
      font: { size: 12 },
    });
    // Levels are held for a while: steps. A continuous value moves by fractions of a step from
    // behaviour to behaviour: a trace through each behaviour's middle (Mitsunaga 2008 Fig. 6-7).
    const steps = p.trace === "steps";
    const x = [];
    const y = [];
    const text = [];
    for (const s of timeline.segments) {
      x.push(minutes(steps ? s.start : (s.start + s.end) / 2));
      y.push(s.behaviour[p.name]);
      text.push(`${s.labels[p.name]} (${s.reason})`);
    }
    // The patient's stated preference and acceptable interval, as Mitsunaga 2008 Fig. 6-7 draw them.
    const survey = timeline.survey || {};
    const band = (survey.acceptable || {})[p.name];
    if (band) {
      layout.shapes.push({ type: "rect", xref: "x", yref: `y${axis}`, x0: 0, x1: minutes(span), y0: band[0], y1: band[1], fillcolor: "rgba(0, 158, 115, 0.12)", line: { width: 0 }, layer: "below" });
    }
    const stated = (survey.preferred || {})[p.name];
    if (stated !== undefined) {
      layout.shapes.push({ type: "line", xref: "x", yref: `y${axis}`, x0: 0, x1: minutes(span), y0: stated, y1: stated, line: { color: "#009E73", width: 2, dash: "dash" } });
    }
    const last = timeline.segments[timeline.segments.length - 1];
    if (last && steps) {
      x.push(minutes(last.end));
      y.push(last.behaviour[p.name]);
      text.push(`${valueText(p, last.behaviour[p.name])} (now)`);
    }
    data.push({
      type: "scatter",
      mode: steps ? "lines" : "lines+markers",
      name: p.title,
      showlegend: false,
      x,
      y,
      customdata: text,
      marker: { size: 4 },
      line: { shape: steps ? "hv" : "linear", width: steps ? 3 : 2, color: PALETTE[(i + 2) % PALETTE.length] },
      hovertemplate: "%{customdata}<extra>" + p.title + "</extra>",
      xaxis: "x",
      yaxis: `y${axis}`,
    });
  });

  // Trial windows: shaded across the parameter rows.
  const trials = windows.filter((w) => w.trial).map((w) => [w.start, w.end]);
  if (session && session.window && session.trial && session.status !== "finished") {
    trials.push([session.window.start, Math.max(session.window.start, timeline.elapsed)]);
  }
  for (const [start, end] of trials) {
    layout.shapes.push({
      type: "rect",
      xref: "x",
      yref: "paper",
      x0: minutes(start),
      x1: minutes(end),
      y0: top,
      y1: 1,
      fillcolor: TRIAL_FILL,
      line: { width: 0 },
      layer: "below",
    });
  }
  data.push({
    type: "scatter",
    mode: "markers",
    name: "trial window (perturbed)",
    x: [null],
    y: [null],
    marker: { symbol: "square", size: 14, color: "rgba(230, 159, 0, 0.45)" },
    xaxis: "x",
    yaxis: "y2",
    hoverinfo: "skip",
  });

  // The clinician's actions and notes, as thin lines with a word on top.
  const started = session ? session.started_at : null;
  for (const mark of timeline.marks) {
    const word = MARK_WORDS[mark.type];
    if (!word || !started) continue;
    const at = minutes(activeSecondsAt(mark.at, started, timeline.marks));
    layout.shapes.push({
      type: "line",
      xref: "x",
      yref: "paper",
      x0: at,
      x1: at,
      y0: 0,
      y1: 1,
      line: { color: "#7c3aed", width: 1, dash: "dot" },
    });
  }
  const notes = timeline.marks.filter((m) => MARK_WORDS[m.type] && started);
  if (notes.length) {
    data.push({
      type: "scatter",
      mode: "markers",
      name: "clinician",
      x: notes.map((m) => minutes(activeSecondsAt(m.at, started, timeline.marks))),
      y: notes.map(() => 0),
      customdata: notes.map((m) => (m.type === "note" ? `note: ${m.data.text}` : MARK_WORDS[m.type])),
      marker: { symbol: "triangle-up", size: 11, color: "#7c3aed" },
      hovertemplate: "%{customdata}<extra></extra>",
      xaxis: "x",
      yaxis: "y",
      cliponaxis: false,
    });
  }

  const summary =
    `Policy evolution over ${Math.round(minutes(timeline.elapsed))} min: ${timeline.segments.length} behaviour ` +
    `changes, ${windows.length} windows closed, ${trials.length} trial windows.`;
  return draw(el, data, layout, summary);
}

/** Per cent of the time in each of the parameter's histogram bins, from {bin key: seconds}. */
export function shares(seconds, parameter) {
  const total = Object.values(seconds).reduce((a, b) => a + b, 0);
  return parameter.bins.map((b) => (total > 0 ? (100 * (seconds[b.key] || 0)) / total : 0));
}

/**
 * Time per level of one parameter as bars (Tapus 2008 Fig. 6-9); with the patient's stated
 * preference, a cross on the preferred level's bar.
 */
export function levelHistogram(el, parameter, seconds, preferred) {
  const pct = shares(seconds, parameter);
  const labels = parameter.bins.map((b) => b.label);
  const places = labels.map((_, k) => k + 1);
  const stated = preferred === null || preferred === undefined ? null : binIndex(parameter, preferred);
  const percent = (v) => `${Math.round(v)}%`;
  const data = [
    {
      type: "bar",
      name: "time at level",
      x: places,
      y: pct,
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
      x: [stated + 1],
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
    xaxis: {
      fixedrange: true,
      automargin: true, // long labels on a narrow chart turn on their own rather than overlap
      tickvals: places,
      ticktext: labels.map((label) => wrap(label, 12)),
      range: [0.5, places.length + 0.5],
    },
    bargap: 0.35,
  };
  const words = labels.map((label, k) => `${label} ${Math.round(pct[k])}%`).join(", ");
  const pref = stated !== null ? `; stated preference ${valueText(parameter, preferred)}` : "";
  return draw(el, data, layout, `${parameter.title}, time per level: ${words}${pref}.`);
}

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
  const ran = sessions.filter((s) => s.status === "finished" || s.status === "aborted").slice().reverse();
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
