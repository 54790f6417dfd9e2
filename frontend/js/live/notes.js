// The clinician's log: a note for the timeline, and the overrides, pauses and notes so far,
// newest first, at their session time.

import { formError, showIn } from "../api.js";
import { clock, field, fill, h, keepFocus } from "../dom.js";
import { valueText } from "../parameters.js";

export function notesPart({ parameters, act }) {
  const labelOf = (name, value) => {
    const p = parameters.find((x) => x.name === name);
    return p ? valueText(p, value) : value;
  };
  const WORDS = {
    clinician_override: (d) => `Set by hand: ${Object.entries(d.parameters).map(([k, v]) => `${k} ${labelOf(k, v)}`).join(", ")}`,
    override_cleared: () => "Control given back to the learner",
    learning_frozen: () => "Learning frozen",
    learning_unfrozen: () => "Learning unfrozen",
    note: (d) => `Note: ${d.text}`,
    paused: () => "Paused",
    resumed: () => "Resumed",
    adaptation_gated: (d) => d.message.charAt(0).toUpperCase() + d.message.slice(1),
  };
  const text = h("textarea", { name: "note", rows: 2, maxlength: 2000, dataset: { focusKey: "note" } });
  const error = formError();
  const form = h(
    "form",
    {
      class: "inline note",
      "aria-label": "Add a note",
      onsubmit: async (e) => {
        e.preventDefault();
        if (!text.value.trim()) {
          showIn(error, "Write the note first.");
          text.focus();
          return;
        }
        if (await act("POST", "/notes", { text: text.value.trim() }, { errorBox: error, focus: '[data-focus-key="note"]' })) text.value = "";
      },
    },
    field("Note for the timeline", text),
    h("button", { type: "submit", dataset: { focusKey: "add-note" } }, "Add note"),
  );
  const slot = h("div", { class: "note-slot" });
  const log = h("div", { class: "log-box", tabindex: 0, role: "region", "aria-label": "Log entries, newest first, at session time (minutes:seconds)" });
  const el = h("section", { class: "card notes", "aria-labelledby": "log-title" }, h("h2", { id: "log-title" }, "Clinician's log"), slot, error, log);
  const drawn = { slot: null, log: "" };

  function update({ session: s, timeline: t, connection }) {
    const open = s.status !== "aborted";
    if (open !== drawn.slot) {
      drawn.slot = open;
      keepFocus(slot, () => fill(slot, open ? form : null));
    }
    for (const control of form.querySelectorAll("button, textarea")) control.disabled = connection === "lost";
    const marks = t.marks.filter((m) => WORDS[m.type]).reverse(); // newest first
    const key = JSON.stringify(marks.map((m) => [m.type, m.at]));
    if (key === drawn.log) return;
    drawn.log = key;
    fill(
      log,
      marks.length
        ? h(
            "ol",
            { class: "log", reversed: true },
            marks.map((m) => h("li", { dataset: { type: m.type } }, h("span", { class: "log-time" }, clock(m.active_seconds)), " ", WORDS[m.type](m.data))),
          )
        : h("p", { class: "muted" }, "Nothing yet: overrides, pauses and notes appear here."),
    );
  }
  return { el, error, update };
}
