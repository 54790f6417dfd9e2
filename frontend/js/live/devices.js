// The devices card: whether robot and scale are connected, the scale bridge's own report, and
// the pencils it holds back for the clinician to decide on, and the devices' tokens.

import { fill, h, zonedTime } from "../dom.js";
import { readinessPart } from "./readiness.js";

const HEALTH_WORDS = { ok: "Working", warning: "Warning", error: "Not working" };

function healthView(health) {
  if (!health) return h("p", { class: "muted" }, "No report from the scale bridge yet.");
  return [
    h("p", { class: "health-line" }, "Scale bridge: ", h("span", { class: `badge health-${health.status}` }, HEALTH_WORDS[health.status] || health.status)),
    health.problems && health.problems.length ? h("ul", { class: "problems" }, health.problems.map((p) => h("li", {}, p))) : null,
    h(
      "dl",
      { class: "pairs small" },
      h("dt", {}, "Last reading"),
      h(
        "dd",
        {},
        health.last_reading_grams == null ? "—" : `${health.last_reading_grams} g`,
        health.seconds_since_reading == null ? "" : ` (${Math.round(health.seconds_since_reading)} s before the report)`,
      ),
      h("dt", {}, "Waiting to send"),
      h("dd", {}, `${health.spool} event${health.spool === 1 ? "" : "s"}`),
      health.held ? [h("dt", {}, "Not counted, held"), h("dd", {}, `${health.held} event${health.held === 1 ? "" : "s"}`)] : null,
      h("dt", {}, "Reported"),
      h("dd", {}, zonedTime(health.at)),
    ),
  ];
}

export function devicesPart(held, tokens) {
  const readiness = readinessPart();
  const health = h("div", { class: "scale-health" });
  const el = h("section", { class: "card devices", "aria-labelledby": "devices-title" }, h("h2", { id: "devices-title" }, "Robot and scale"), readiness.el, health, held.panel, tokens.el);
  let drawn = "";
  function update(view) {
    readiness.update(view);
    tokens.update(view);
    const key = JSON.stringify(view.session.scale_health);
    if (key !== drawn) {
      drawn = key;
      fill(health, healthView(view.session.scale_health));
    }
    for (const control of held.panel.querySelectorAll("button")) control.disabled = view.connection === "lost";
  }
  return { el, update };
}
