// "How the robot's behaviour changed": each parameter's level over session time, the windows
// where the behaviour changed marked, the exercises of every window (or, scored by motion
// capture, each behaviour's reward) as bars underneath and the clinician's actions in a strip
// of their own.

import { isScored, scoreText } from "../live/session-state.js";
import { valueText } from "../parameters.js";
import { GRID, PALETTE, draw, minutes } from "./plotly.js";

const CHANGE_FILL = "rgba(176, 111, 0, 0.10)"; // pale, behind the lines: the strip carries the contrast
const CHANGE_EDGE = "#B06F00"; // 4.1:1 on white
const ACTION_INK = "#6d28d9"; // 6.4:1 on white
// Heights in pixels: a row per parameter, so six of Mitsunaga's rows are as tall as three of
// Tapus's; each gap holds the title of the row under it.
const BARS_PX = 100;
const ACTIONS_PX = 50;
const ROW_PX = 64;
const GAP_PX = 22;
const LANES = 4; // actions close together step down a lane instead of piling up

/** What each of the clinician's marks is called on the chart, and its symbol. */
export const ACTION_MARKS = {
  clinician_override: ["set by hand", "diamond"],
  override_cleared: ["back to the learner", "diamond-open"],
  learning_frozen: ["learning frozen", "square"],
  learning_unfrozen: ["learning unfrozen", "square-open"],
  note: ["note", "circle"],
  paused: ["paused", "triangle-down"],
  resumed: ["resumed", "triangle-up"],
};

const sameBehaviour = (a, b) => Object.keys(a).every((k) => a[k] === b[k]);

/** The closed windows, each with ``changed``: its behaviour differs from the window before. */
export function windowsWithChanges(windows) {
  return windows.map((w, i) => ({ ...w, changed: i > 0 && !sameBehaviour(w.behaviour, windows[i - 1].behaviour) }));
}

/** Whether the running window's behaviour differs from the last closed window's. */
function runningChanged(session, windows) {
  const last = windows[windows.length - 1];
  if (!last) return false;
  return session.behaviour.some((p) => (p.level ?? p.value) !== last.behaviour[p.name]);
}

/** The clinician's marks that have a session time, each in the first lane free at its time. */
export function actionMarks(marks, span) {
  const room = Math.max(span, 60) * 0.04; // marks nearer than this share no lane
  const lastInLane = Array(LANES).fill(-Infinity);
  return marks
    .filter((m) => ACTION_MARKS[m.type] && m.active_seconds !== null && m.active_seconds !== undefined)
    .map((m) => {
      let lane = lastInLane.findIndex((x) => m.active_seconds - x >= room);
      if (lane < 0) lane = lastInLane.indexOf(Math.min(...lastInLane));
      lastInLane[lane] = m.active_seconds;
      return { ...m, lane };
    });
}

function exerciseBars(windows, session) {
  const bar = (list, name, marker) => ({
    type: "bar",
    name,
    x: list.map((w) => minutes((w.start + w.end) / 2)),
    y: list.map((w) => w.exercises),
    width: list.map((w) => minutes(w.end - w.start) * 0.92),
    marker,
    hovertemplate: "%{y} exercises<extra>" + name + "</extra>",
    xaxis: "x",
    yaxis: "y",
  });
  const traces = [bar(windows, "exercises per window", { color: PALETTE[0] })];
  if (session && session.window && !session.ended) {
    const w = session.window;
    // Outlined, not pale: the running window keeps the bars' contrast.
    const marker = { color: "#ffffff", line: { color: PALETTE[0], width: 2 } };
    traces.push(bar([{ start: w.start, end: w.end, exercises: w.exercises }], "running window so far", marker));
  }
  return traces;
}

/** Each closed behaviour's reward R (Mitsunaga 2008 eq. 1); none for a running one or one that
 * motion capture did not cover. */
function rewardBars(windows) {
  return [
    {
      type: "bar",
      name: "reward per behaviour",
      x: windows.map((w) => minutes((w.start + w.end) / 2)),
      y: windows.map((w) => (isScored(w) ? w.reward : null)),
      width: windows.map((w) => minutes(w.end - w.start) * 0.92),
      customdata: windows.map((w) => `behaviour ${w.index + 1}: ${scoreText(w)}`),
      marker: { color: PALETTE[0] },
      hovertemplate: "%{customdata}<extra></extra>",
      xaxis: "x",
      yaxis: "y",
    },
  ];
}

// A tick label's height and some air, in pixels: a shorter row shows fewer ticks.
const TICK_PIXELS = 18;

function parameterRow(p, i, [lo, hi], timeline, span) {
  const axis = i + 2;
  // Every level of an ordinal parameter is named; a continuous one's round ticks are thinned
  // to what its row holds.
  const fit = Math.max(2, Math.floor(ROW_PX / TICK_PIXELS));
  const every = p.trace === "steps" ? 1 : Math.ceil(p.axis.ticks.length / fit);
  const ticks = p.axis.ticks.filter((_, k) => k % every === 0);
  const yaxis = {
    domain: [lo, hi],
    range: p.axis.range,
    tickvals: ticks.map((t) => t.value),
    ticktext: ticks.map((t) => (t.label.length > 20 ? `${t.label.slice(0, 19)}…` : t.label)),
    gridcolor: GRID,
    zeroline: false,
    fixedrange: true,
    anchor: "x",
  };
  const title = { text: `<b>${p.title}</b>`, xref: "paper", yref: `y${axis} domain`, x: 0, y: 1.02, xanchor: "left", yanchor: "bottom", showarrow: false, font: { size: 12 } };
  // Levels are held for a while: steps. A continuous value moves by fractions of a step from
  // behaviour to behaviour: a trace through each behaviour's middle (Mitsunaga 2008 Fig. 6-7).
  const steps = p.trace === "steps";
  const x = [];
  const y = [];
  const text = [];
  for (const s of timeline.segments) {
    x.push(minutes(steps ? s.start : (s.start + s.end) / 2));
    y.push(s.behaviour[p.name]);
    text.push(s.labels[p.name]);
  }
  const last = timeline.segments[timeline.segments.length - 1];
  if (last && steps) {
    x.push(minutes(last.end));
    y.push(last.behaviour[p.name]);
    text.push(`${valueText(p, last.behaviour[p.name])} (now)`);
  }
  const line = {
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
  };
  return { axis, yaxis, title, line, shapes: preferenceShapes(p, axis, timeline.survey || {}, span) };
}

/** The patient's stated preference and acceptable interval, as Mitsunaga 2008 Fig. 6-7 draw them. */
function preferenceShapes(p, axis, survey, span) {
  const shapes = [];
  const band = (survey.acceptable || {})[p.name];
  if (band) {
    shapes.push({ type: "rect", xref: "x", yref: `y${axis}`, x0: 0, x1: minutes(span), y0: band[0], y1: band[1], fillcolor: "rgba(0, 122, 90, 0.12)", line: { width: 0 }, layer: "below" });
  }
  const stated = (survey.preferred || {})[p.name];
  if (stated !== undefined) {
    shapes.push({ type: "line", xref: "x", yref: `y${axis}`, x0: 0, x1: minutes(span), y0: stated, y1: stated, line: { color: "#007A5A", width: 2, dash: "dash" } });
  }
  return shapes;
}

/** A pale band behind the rows and a solid strip on top, over each window whose behaviour changed. */
function changeShapes(changes, top) {
  return changes.flatMap(([start, end]) => [
    { type: "rect", xref: "x", yref: "paper", x0: minutes(start), x1: minutes(end), y0: top, y1: 1, fillcolor: CHANGE_FILL, line: { width: 0 }, layer: "below" },
    { type: "rect", xref: "x", yref: "paper", x0: minutes(start), x1: minutes(end), y0: 0.985, y1: 1, fillcolor: CHANGE_EDGE, line: { width: 0 } },
  ]);
}

function actionTraces(marks, axis) {
  // An empty trace keeps the actions' strip (and its title) in place before the first action.
  const strip = { type: "scatter", mode: "markers", x: [null], y: [null], showlegend: false, hoverinfo: "skip", xaxis: "x", yaxis: `y${axis}` };
  const traces = Object.entries(ACTION_MARKS)
    .map(([type, [word, symbol]]) => {
      const mine = marks.filter((m) => m.type === type);
      if (!mine.length) return null;
      return {
        type: "scatter",
        mode: "markers",
        name: word,
        x: mine.map((m) => minutes(m.active_seconds)),
        y: mine.map((m) => m.lane),
        customdata: mine.map((m) => (m.type === "note" ? `note: ${m.data.text}` : word)),
        marker: { symbol, size: 11, color: ACTION_INK, line: { color: ACTION_INK, width: 1.5 } },
        hovertemplate: "%{customdata}<extra></extra>",
        xaxis: "x",
        yaxis: `y${axis}`,
        cliponaxis: false,
      };
    })
    .filter(Boolean);
  return [strip, ...traces];
}

/** The bars', the actions' and each parameter's vertical domain (shares of the plot), bottom up. */
function domains(n) {
  const plot = BARS_PX + ACTIONS_PX + n * ROW_PX + (n + 1) * GAP_PX;
  const share = (px) => px / plot;
  const bars = [0, share(BARS_PX)];
  const actions = [share(BARS_PX + GAP_PX), share(BARS_PX + GAP_PX + ACTIONS_PX)];
  const rowLow = (i) => share(BARS_PX + ACTIONS_PX + 2 * GAP_PX + (n - 1 - i) * (ROW_PX + GAP_PX));
  const rows = Array.from({ length: n }, (_, i) => [rowLow(i), rowLow(i) + share(ROW_PX)]);
  return { plot, bars, actions, rows, top: rows.length ? rows[n - 1][0] : actions[1] };
}

/**
 * The chart on ``el`` from the timeline (GET .../timeline) and the session (GET .../{id});
 * ``byPose``: motion capture scores the behaviours (bars of rewards, not of exercises).
 */
export function behaviourChart(el, timeline, session, byPose = false) {
  const params = timeline.parameters;
  const n = params.length;
  const span = Math.max(timeline.session_seconds, timeline.elapsed);
  const windows = windowsWithChanges(timeline.windows);
  const marks = actionMarks(timeline.marks, span);
  const place = domains(n);
  const top = place.top;
  const actionAxis = n + 2; // after the bars' axis and one per parameter
  const margin = { l: 150, r: 16, t: 24, b: 96 };
  const layout = {
    height: place.plot + margin.t + margin.b,
    margin,
    showlegend: true,
    legend: { orientation: "h", x: 0, y: -0.14, yanchor: "top" },
    hovermode: "closest",
    xaxis: { range: [0, minutes(span)], title: { text: "session time (min)" }, gridcolor: GRID, zeroline: false, anchor: "y" },
    yaxis: { domain: place.bars, title: { text: byPose ? "reward R" : "exercises" }, gridcolor: GRID, rangemode: "tozero", fixedrange: true },
    [`yaxis${actionAxis}`]: { domain: place.actions, range: [LANES - 0.5, -0.5], showticklabels: false, showgrid: false, zeroline: false, fixedrange: true, anchor: "x" },
    shapes: [],
    annotations: [{ text: "<b>Your actions</b>", xref: "paper", yref: `y${actionAxis} domain`, x: 0, y: 1.02, xanchor: "left", yanchor: "bottom", showarrow: false, font: { size: 12 } }],
  };
  const data = byPose ? rewardBars(windows) : exerciseBars(windows, session);
  params.forEach((p, i) => {
    const row = parameterRow(p, i, place.rows[i], timeline, span);
    layout[`yaxis${row.axis}`] = row.yaxis;
    layout.annotations.push(row.title);
    layout.shapes.push(...row.shapes);
    data.push(row.line);
  });
  const changes = windows.filter((w) => w.changed).map((w) => [w.start, w.end]);
  if (session && session.window && !session.ended && runningChanged(session, timeline.windows)) {
    changes.push([session.window.start, Math.max(session.window.start, timeline.elapsed)]);
  }
  layout.shapes.push(...changeShapes(changes, top));
  data.push({
    type: "scatter",
    mode: "markers",
    name: "behaviour changed",
    x: [null],
    y: [null],
    marker: { symbol: "square", size: 14, color: CHANGE_EDGE },
    xaxis: "x",
    yaxis: "y2",
    hoverinfo: "skip",
  });
  data.push(...actionTraces(marks, actionAxis));
  const summary =
    `How the robot's behaviour changed over ${Math.round(minutes(timeline.elapsed))} min: ` +
    `${changes.length} window${changes.length === 1 ? "" : "s"} with a new behaviour, ${windows.length} ${byPose ? "behaviours scored" : "windows closed"}, ` +
    `${marks.length} of your actions. The table below has the same figures.`;
  return draw(el, data, layout, summary);
}
