// Held events: what a bridge sent that the server would not use, kept by the bridge until the
// clinician decides (GET/POST /api/sessions/{id}/held-events). Pencils the scale counted (a wrong
// clock on the scale's computer, before the start, while paused): counted now or discarded.
// Motion-capture frames refused for their time (late, ahead of the server's clock): their
// behaviour was scored without them, so they can only be discarded; one row per cause.

import { api, formError, showIn } from "./api.js";
import { fill, h, zonedTime } from "./dom.js";

const HELD_TYPES = new Set(["exercise_held", "pose_held", "held_resolved", "exercise_counted_late"]);

/** Whether a log entry changes the held events. */
export function changesHeld(entry) {
  return HELD_TYPES.has(entry.type);
}

const HINT_RUNNING =
  "The server did not count these; the scale bridge keeps them until you decide. Count one to add it to the running window, or discard it.";
const HINT_ENDED =
  "The server did not count these. The session has ended: counting one adds it to the session's total as a late correction (the robot does not learn from it), or discard it.";
const HINT_FRAMES =
  "The server refused these motion-capture frames for their time; the bridge keeps them until you decide. Their behaviour was scored without them and cannot take them now: discard them once noted (the session's record keeps that they were refused, and why).";
// The bridge names the batch a held run of frames came from; rows group them by cause.
const FRAMES_OF_BATCH = /^\d+ frame\(s\) of batch [^:]+: /;

const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;

function title(pencils, frames) {
  if (pencils && frames) return "Pencils and frames not used";
  return frames ? "Motion-capture frames not used" : "Pencils not counted";
}

/**
 * A panel listing the held events with Count and Discard; ``update()`` re-reads them.
 * ``ended()`` says whether the session has ended (counting is then a late correction).
 */
export function heldPanel(sessionId, ended = () => false) {
  const list = h("ul", { class: "held-events" });
  const error = formError();
  const heading = h("h3", {}, title(true, false));
  const hint = h("p", { class: "hint" }, HINT_RUNNING);
  const framesHint = h("p", { class: "hint", hidden: true }, HINT_FRAMES);
  const panel = h("div", { class: "held", hidden: true, "aria-live": "polite" }, heading, hint, framesHint, list, error);

  async function decide(events, action) {
    error.hidden = true;
    try {
      for (const event of events) {
        await api("POST", `/sessions/${sessionId}/held-events/${encodeURIComponent(event.id)}/${action}`);
      }
      await update();
    } catch (failure) {
      showIn(error, failure);
    }
  }

  function pencilRow(event) {
    const at = zonedTime(event.estimated_at || event.occurred_at);
    return h(
      "li",
      { dataset: { heldId: event.id, kind: "exercise" } },
      h("span", {}, `${plural(event.count, "pencil")} at ${at}: ${event.reason}`),
      h(
        "span",
        { class: "button-row" },
        h("button", { type: "button", class: "primary", onclick: () => decide([event], "accept") }, "Count it"),
        h("button", { type: "button", onclick: () => decide([event], "discard") }, "Discard"),
      ),
    );
  }

  function framesRow([cause, events]) {
    const frames = events.reduce((sum, e) => sum + e.frames, 0);
    const from = zonedTime(events[0].occurred_at);
    const to = zonedTime(events[events.length - 1].last_at);
    const batches = events.length === 1 ? "" : ` (${events.length} batches)`;
    return h(
      "li",
      { dataset: { heldId: events[0].id, kind: "pose" } },
      h("span", {}, `${plural(frames, "frame")} from ${from} to ${to}${batches}: ${cause}`),
      h("span", { class: "button-row" }, h("button", { type: "button", onclick: () => decide(events, "discard") }, "Discard")),
    );
  }

  function byCause(events) {
    const causes = new Map();
    for (const event of events) {
      const cause = event.reason.replace(FRAMES_OF_BATCH, "");
      causes.set(cause, [...(causes.get(cause) || []), event]);
    }
    return [...causes];
  }

  async function update() {
    const events = await api("GET", `/sessions/${sessionId}/held-events`);
    const waiting = events.filter((e) => e.status === "held");
    const pencils = waiting.filter((e) => e.kind !== "pose");
    const frames = waiting.filter((e) => e.kind === "pose");
    heading.textContent = title(pencils.length > 0, frames.length > 0);
    hint.textContent = ended() ? HINT_ENDED : HINT_RUNNING;
    hint.hidden = pencils.length === 0;
    framesHint.hidden = frames.length === 0;
    fill(list, [...pencils.map(pencilRow), ...byCause(frames).map(framesRow)]);
    panel.hidden = waiting.length === 0;
  }

  return { panel, update };
}
