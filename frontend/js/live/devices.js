// The devices card: whether robot, scale (and motion capture) are connected, each bridge's own
// report (the scale's; motion capture's in a session scored by it), what the bridges hold back
// for the clinician to decide on, and the devices' tokens.

import { fill, h, plural, zonedTime } from "../dom.js";
import { readinessPart } from "./readiness.js";
import { hasEnded, scoredByPose } from "./session-state.js";

const HEALTH_WORDS = { ok: "Working", warning: "Warning", error: "Not working" };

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

function healthView(bridge, health, ended) {
  if (!health) return h("p", { class: "muted" }, ended ? `No report from the ${bridge.name.toLowerCase()}; the session has ended.` : `No report from the ${bridge.name.toLowerCase()} yet.`);
  // Its last report is history once the session ends: not "Working", which reads as needed now.
  const badge = ended
    ? h("span", { class: "badge health-ended" }, "No longer needed")
    : h("span", { class: `badge health-${health.status}` }, HEALTH_WORDS[health.status] || health.status);
  const pairs = [...bridge.lines(health), ...(health.held ? [["Held for you", plural(health.held, bridge.device === "scale" ? "event" : "batch")]] : []), ["Reported", zonedTime(health.at)]];
  return [
    h("p", { class: "health-line" }, `${bridge.name}: `, badge),
    !ended && health.problems && health.problems.length ? h("ul", { class: "problems" }, health.problems.map((p) => h("li", {}, p))) : null,
    h("dl", { class: "pairs small" }, pairs.map(([term, value]) => [h("dt", {}, term), h("dd", {}, value)])),
  ];
}

export function devicesPart({ protocol }, held, tokens) {
  // The scale's bridge belongs to the sessions it counts exercises for; motion capture's to the
  // sessions it scores.
  const used = { scale: !scoredByPose(protocol), mocap: scoredByPose(protocol) };
  const readiness = readinessPart();
  const boxes = BRIDGES.map((bridge) => ({ bridge, el: h("div", { class: `bridge-health ${bridge.device}-health`, hidden: true }), drawn: "" }));
  const el = h("section", { class: "card devices", "aria-labelledby": "devices-title" }, h("h2", { id: "devices-title" }, "Devices"), readiness.el, boxes.map((b) => b.el), held.panel, tokens.el);
  function update(view) {
    readiness.update(view);
    tokens.update(view);
    for (const box of boxes) {
      box.el.hidden = !used[box.bridge.device];
      const health = view.session[box.bridge.field];
      const ended = hasEnded(view.session);
      const key = JSON.stringify([health ?? null, ended]);
      if (box.el.hidden || key === box.drawn) continue;
      box.drawn = key;
      fill(box.el, healthView(box.bridge, health, ended));
    }
    for (const control of held.panel.querySelectorAll("button")) control.disabled = view.connection === "lost";
  }
  return { el, update };
}
