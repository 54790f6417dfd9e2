// Held events: pencils the scale bridge counted that the server would not (a wrong clock on the
// scale's computer, before the start, while paused). The bridge keeps them; the clinician counts
// each one now or discards it (GET/POST /api/sessions/{id}/held-events).

import { api, formError, showIn } from "./api.js";
import { fill, h, zonedTime } from "./dom.js";

const HELD_TYPES = new Set(["exercise_held", "held_resolved", "exercise_counted_late"]);

/** Whether a log entry changes the held events. */
export function changesHeld(entry) {
  return HELD_TYPES.has(entry.type);
}

const HINT_RUNNING =
  "The server did not count these; the scale bridge keeps them until you decide. Count one to add it to the running window, or discard it.";
const HINT_ENDED =
  "The server did not count these. The session has ended: counting one adds it to the session's total as a late correction (the robot does not learn from it), or discard it.";

/**
 * A panel listing the held events with Count and Discard; ``update()`` re-reads them.
 * ``ended()`` says whether the session has ended (counting is then a late correction).
 */
export function heldPanel(sessionId, ended = () => false) {
  const list = h("ul", { class: "held-events" });
  const error = formError();
  const hint = h("p", { class: "hint" }, HINT_RUNNING);
  const panel = h(
    "div",
    { class: "held", hidden: true, "aria-live": "polite" },
    h("h3", {}, "Pencils not counted"),
    hint,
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
    hint.textContent = ended() ? HINT_ENDED : HINT_RUNNING;
    fill(list, waiting.map(row));
    panel.hidden = waiting.length === 0;
  }

  return { panel, update };
}
