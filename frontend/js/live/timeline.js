// The session's charts, each with a table of the same figures: how the robot's behaviour
// changed (with the exercises, or the behaviours' rewards, and the clinician's actions), and the
// time spent at each level.

import { clock, fill, h } from "../dom.js";
import { ACTION_MARKS, actionMarks, behaviourChart, windowsWithChanges } from "../charts/behaviour-chart.js";
import { levelHistogram, shares } from "../charts/histogram.js";
import { purge } from "../charts/plotly.js";
import { valueText } from "../parameters.js";
import { isScored, scoredByPose } from "./session-state.js";

const table = (caption, head, rows) =>
  h(
    "div",
    { class: "table-wrap" },
    h("table", {}, h("caption", {}, caption), h("thead", {}, h("tr", {}, head.map((x) => h("th", { scope: "col" }, x)))), h("tbody", {}, rows)),
  );

// The columns a window's score takes: exercises counted, or motion capture's reward (Mitsunaga 2008).
const EXERCISE_COLUMNS = [["Exercises", (w) => String(w.exercises)]];
const POSE_COLUMNS = [
  ["Reward R", (w) => (isScored(w) ? String(Math.round(w.reward)) : "not scored")],
  ["Movement (mm)", (w) => (isScored(w) ? String(Math.round(w.movement_mm)) : "—")],
  ["Gaze at the robot", (w) => (isScored(w) ? w.gaze_fraction.toFixed(2) : "—")],
];

function windowsTable(parameters, timeline, byPose) {
  const windows = windowsWithChanges(timeline.windows);
  if (!windows.length) return h("p", { class: "muted" }, byPose ? "No behaviour has been scored yet." : "No window has closed yet.");
  const columns = byPose ? POSE_COLUMNS : EXERCISE_COLUMNS;
  return table(
    byPose ? "Each behaviour: the robot's settings and its reward" : "Each window: its behaviour and the exercises counted",
    [byPose ? "Behaviour" : "Window", "Session time", ...parameters.map((p) => p.title), ...columns.map(([title]) => title), "Behaviour changed"],
    windows.map((w) =>
      h(
        "tr",
        {},
        h("td", {}, String(w.index + 1)),
        h("td", {}, `${clock(w.start)}–${clock(w.end)}`),
        parameters.map((p) => h("td", {}, valueText(p, w.behaviour[p.name]))),
        columns.map(([, cell]) => h("td", { class: "num" }, cell(w))),
        h("td", {}, w.changed ? "yes" : "—"),
      ),
    ),
  );
}

function actionsTable(timeline) {
  const span = Math.max(timeline.session_seconds, timeline.elapsed);
  const marks = actionMarks(timeline.marks, span);
  if (!marks.length) return null;
  return table(
    "Your actions",
    ["Session time", "Action"],
    marks.map((m) => h("tr", {}, h("td", {}, clock(m.active_seconds)), h("td", {}, m.type === "note" ? `note: ${m.data.text}` : ACTION_MARKS[m.type][0]))),
  );
}

function levelsTable(parameter, seconds, preferred) {
  const pct = shares(seconds, parameter);
  const stated = preferred === null || preferred === undefined ? null : valueText(parameter, preferred);
  return table(
    `${parameter.title}: share of session time${stated ? `; the patient preferred ${stated}` : ""}`,
    ["Level", "% of session time"],
    parameter.bins.map((b, k) => h("tr", {}, h("td", {}, b.label), h("td", { class: "num" }, `${Math.round(pct[k])}%`))),
  );
}

/** A chart and, behind a disclosure, its table; the table redrawn only when its figures change. */
function withTable(chart, summary) {
  const slot = h("div", {});
  const details = h("details", { class: "chart-table" }, h("summary", {}, summary), slot);
  let drawn = "";
  return {
    el: [chart, details],
    show(key, build) {
      if (key === drawn) return;
      drawn = key;
      fill(slot, build());
    },
  };
}

export function timelinePart({ parameters, protocol }, onFailure) {
  const byPose = scoredByPose(protocol);
  const chart = h("div", { class: "chart", id: "policy-chart" });
  const behaviourTable = withTable(chart, "Show as a table");
  const histograms = parameters.map((p) => h("div", { class: "chart histogram", id: `hist-${p.name}`, dataset: { parameter: p.name } }));
  const levelTables = parameters.map((p, i) => withTable(histograms[i], `${p.title} as a table`));
  const note = h("p", { class: "hint" });
  const el = [
    h(
      "section",
      { class: "card behaviour-chart", "aria-labelledby": "policy-title" },
      h("h2", { id: "policy-title" }, "How the robot's behaviour changed"),
      h("p", { class: "hint" }, `Each setting over session time; an orange strip on top marks a window where the robot tried a different behaviour. ${byPose ? "Bars: each behaviour's reward R from motion capture (higher: the person moved less and met the robot's gaze more)" : "Bars: exercises per window"}; the strip above them: your actions and notes.`),
      behaviourTable.el,
    ),
    h(
      "section",
      { class: "card", "aria-labelledby": "hist-title" },
      h("h2", { id: "hist-title" }, "Time per level"),
      note,
      h("div", { class: "histograms" }, levelTables.map((t, i) => h("div", { class: "histogram-cell" }, t.el))),
    ),
  ];

  function update({ session, timeline }) {
    const preferred = timeline.survey ? timeline.survey.preferred : null;
    behaviourChart(chart, timeline, session, byPose).catch(onFailure);
    behaviourTable.show(JSON.stringify([timeline.windows, timeline.marks]), () => [windowsTable(parameters, timeline, byPose), actionsTable(timeline)]);
    parameters.forEach((p, i) => {
      const pref = preferred ? preferred[p.name] : null;
      levelHistogram(histograms[i], p, timeline.seconds_at_level[p.name], pref).catch(onFailure);
      levelTables[i].show(JSON.stringify([timeline.seconds_at_level[p.name], pref]), () => levelsTable(p, timeline.seconds_at_level[p.name], pref));
    });
    // Tapus's figures count levels; a continuous value (Mitsunaga's) is counted in step-wide bins.
    const where = parameters.every((p) => p.trace === "steps") ? "at each level (Tapus 2008 Fig. 6–9)" : "in each step-wide range of values";
    note.textContent = preferred
      ? `Share of session time ${where}; the cross marks what the patient said they preferred.`
      : `Share of session time ${where}; after the survey, a cross marks the patient's stated preference.`;
  }

  function close() {
    for (const c of [chart, ...histograms]) purge(c);
  }
  return { el, update, close };
}
