// The devices card: whether robot, scale (and motion capture) are connected, each bridge's own
// report (the scale's; motion capture's in a session scored by it), what the bridges hold back
// for the clinician to decide on, and the devices' tokens.

import { fill, h, zonedTime } from "../dom.js";
import { readinessPart } from "./readiness.js";

const HEALTH_WORDS = { ok: "Working", warning: "Warning", error: "Not working" };

const plural = (n, word) => `${n} ${word}${n === 1 ? "" : word.endsWith("h") ? "es" : "s"}`;

// Per bridge: its name, the view's field, and the lines of its report beyond the shared ones.
const BRIDGES = [
  {
    device: "scale",
    name: "Scale bridge",
    field: "scale_health",
    lines: (health) => [
      [
        "Last reading",
        [
          health.last_reading_grams == null ? "—" : `${health.last_reading_grams} g`,
          health.seconds_since_reading == null ? "" : ` (${Math.round(health.seconds_since_reading)} s before the report)`,
        ].join(""),
      ],
      ["Waiting to send", plural(health.spool, "event")],
    ],
  },
  {
    device: "mocap",
    name: "Motion-capture bridge",
    field: "mocap_health",
    lines: (health) => [
      ["Last frame", health.seconds_since_frame == null ? "none yet" : `${health.seconds_since_frame.toFixed(1)} s before the report`],
      ["Frames refused", health.frames_refused ? `${health.frames_refused} of ${health.frames_read}` : "none"],
      ["Waiting to send", plural(health.spool, "batch")],
    ],
  },
];

function healthView(bridge, health) {
  if (!health) return h("p", { class: "muted" }, `No report from the ${bridge.name.toLowerCase()} yet.`);
  const pairs = [...bridge.lines(health), ...(health.held ? [["Held for you", plural(health.held, bridge.device === "scale" ? "event" : "batch")]] : []), ["Reported", zonedTime(health.at)]];
  return [
    h("p", { class: "health-line" }, `${bridge.name}: `, h("span", { class: `badge health-${health.status}` }, HEALTH_WORDS[health.status] || health.status)),
    health.problems && health.problems.length ? h("ul", { class: "problems" }, health.problems.map((p) => h("li", {}, p))) : null,
    h("dl", { class: "pairs small" }, pairs.map(([term, value]) => [h("dt", {}, term), h("dd", {}, value)])),
  ];
}

export function devicesPart(held, tokens) {
  const readiness = readinessPart();
  const boxes = BRIDGES.map((bridge) => ({ bridge, el: h("div", { class: `bridge-health ${bridge.device}-health`, hidden: true }), drawn: "" }));
  const el = h("section", { class: "card devices", "aria-labelledby": "devices-title" }, h("h2", { id: "devices-title" }, "Devices"), readiness.el, boxes.map((b) => b.el), held.panel, tokens.el);
  function update(view) {
    readiness.update(view);
    tokens.update(view);
    const devices = view.session.devices || {};
    for (const box of boxes) {
      // A bridge the session has no use for (motion capture in a scale session) is not shown.
      box.el.hidden = box.bridge.device !== "scale" && !devices[box.bridge.device];
      const health = view.session[box.bridge.field];
      const key = JSON.stringify(health ?? null);
      if (box.el.hidden || key === box.drawn) continue;
      box.drawn = key;
      fill(box.el, healthView(box.bridge, health));
    }
    for (const control of held.panel.querySelectorAll("button")) control.disabled = view.connection === "lost";
  }
  return { el, update };
}
