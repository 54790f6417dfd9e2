// Held events: pencils the scale bridge counted that the server would not (a wrong clock on the
// scale's computer, before the start, while paused). The bridge keeps them; the clinician counts
// each one now or discards it (GET/POST /api/sessions/{id}/held-events).

import { api, formError, showIn } from "./api.js";
import { fill, h, zonedTime } from "./dom.js";

const HELD_TYPES = new Set(["exercise_held", "held_resolved"]);

/** Whether a log entry changes the held events. */
export function changesHeld(entry) {
  return HELD_TYPES.has(entry.type);
}

/** A panel listing the held events with Count and Discard; ``update()`` re-reads them. */
export function heldPanel(sessionId) {
  const list = h("ul", { class: "held-events" });
  const error = formError();
  const panel = h(
    "div",
    { class: "held", hidden: true, "aria-live": "polite" },
    h("h3", {}, "Pencils not counted"),
    h(
      "p",
      { class: "hint" },
      "The server did not count these; the scale bridge keeps them until you decide. Count one to add it to the running window, or discard it.",
    ),
    list,
    error,
  );

  async function decide(event, action) {
    error.hidden = true;
    try {
      await api("POST", `/sessions/${sessionId}/held-events/${encodeURIComponent(event.id)}/${action}`);
      await update();
    } catch (failure) {
      showIn(error, failure);
    }
  }

  function row(event) {
    const pencils = `${event.count} pencil${event.count === 1 ? "" : "s"}`;
    const at = zonedTime(event.estimated_at || event.occurred_at);
    return h(
      "li",
      { dataset: { heldId: event.id } },
      h("span", {}, `${pencils} at ${at}: ${event.reason}`),
      h(
        "span",
        { class: "button-row" },
        h("button", { type: "button", class: "primary", onclick: () => decide(event, "accept") }, "Count it"),
        h("button", { type: "button", onclick: () => decide(event, "discard") }, "Discard"),
      ),
    );
  }

  async function update() {
    const events = await api("GET", `/sessions/${sessionId}/held-events`);
    const waiting = events.filter((e) => e.status === "held");
    fill(list, waiting.map(row));
    panel.hidden = waiting.length === 0;
  }

  return { panel, update };
}
