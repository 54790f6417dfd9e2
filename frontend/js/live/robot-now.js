// "The robot now": the behaviour it was told, in large type, and what it says; the clinician
// sets a parameter by hand here. The list is a polite live region: it changes (and so speaks)
// only when the behaviour does.

import { formError } from "../api.js";
import { field, fill, h, keepFocus } from "../dom.js";
import { valueInput } from "../parameters.js";
import { hasEnded, deciderTag } from "./session-state.js";

function overrideForm({ parameters, act }, errorBox) {
  const parameter = h("select", { name: "override-parameter", dataset: { focusKey: "override-parameter" } });
  for (const p of parameters) parameter.append(h("option", { value: p.name }, p.title));
  const levelSlot = h("div", { class: "override-level" });
  let level = null;
  let chosen = false; // the clinician picked a level: it no longer follows the behaviour
  let behaviour = [];

  function follow() {
    // A level list for a parameter with levels, a number within bounds for a continuous one,
    // showing the level the robot has now.
    const p = parameters.find((x) => x.name === parameter.value);
    const now = behaviour.find((b) => b.name === p.name) || {};
    level = valueInput(p, { name: "override-level", current: now.level ?? now.value ?? null, required: true, dataset: { focusKey: "override-level" } });
    level.addEventListener("input", () => (chosen = true));
    level.addEventListener("change", () => (chosen = true));
    keepFocus(levelSlot, () => fill(levelSlot, field(p.entry.label, level, { hint: p.entry.hint })));
  }
  parameter.addEventListener("change", () => {
    chosen = false;
    follow();
  });
  const form = h(
    "form",
    {
      class: "inline override",
      "aria-label": "Set a parameter by hand",
      onsubmit: async (e) => {
        e.preventDefault();
        const body = { parameters: { [parameter.value]: level.readValue() } };
        if (await act("POST", "/override", body, { errorBox, focus: '[data-focus-key="override"]' })) {
          chosen = false;
          follow();
        }
      },
    },
    field("Set by hand", parameter),
    levelSlot,
    h("button", { type: "submit", dataset: { focusKey: "override" } }, "Set"),
  );
  return {
    form,
    /** Follow the robot's behaviour unless the clinician has picked a level to set. */
    follow(next) {
      const changed = JSON.stringify(next) !== JSON.stringify(behaviour);
      behaviour = next;
      if (!level || (changed && !chosen)) follow();
    },
  };
}

export function robotNowPart(ctx) {
  const { parameters, act } = ctx;
  const tag = h("span", { class: "tag" });
  const list = h("dl", { class: "behaviour", "aria-live": "polite" });
  const say = h("blockquote", { class: "say" });
  const slot = h("div", { class: "override-slot" });
  const error = formError();
  const override = overrideForm(ctx, error);
  const clear = h(
    "button",
    { type: "button", class: "primary", dataset: { focusKey: "clear-override" }, onclick: () => act("DELETE", "/override", undefined, { errorBox: error, focus: '[data-focus-key="override"]' }) },
    "Give control back to the learner",
  );
  const el = h(
    "section",
    { class: "card now", "aria-labelledby": "now-title" },
    h("div", { class: "card-head" }, h("h2", { id: "now-title" }, "The robot now"), tag),
    list,
    say,
    slot,
    error,
  );
  const drawn = { list: "", slot: "", say: "" };

  function update({ session: s, command, connection }) {
    const [words, cls] = deciderTag(s);
    if (tag.textContent !== words) tag.textContent = words;
    tag.className = `tag ${cls}`;
    const key = JSON.stringify(s.behaviour.map((p) => [p.name, p.label]));
    if (key !== drawn.list) {
      drawn.list = key;
      fill(
        list,
        s.behaviour.map((p) => {
          const title = (parameters.find((x) => x.name === p.name) || {}).title || p.name;
          return h("div", { class: "param", dataset: { parameter: p.name } }, h("dt", {}, title), h("dd", {}, p.label));
        }),
      );
    }
    const lines = command ? command.script : [];
    const index = s.window ? s.window.index : s.windows.length;
    const line = !lines.length ? "" : s.status === "created" ? `It will say, for example: “${lines[0]}”` : `“${lines[index % lines.length]}”`;
    if (line !== drawn.say) {
      drawn.say = line;
      fill(say, s.status === "created" && line ? h("span", { class: "muted" }, line) : line);
    }
    const live = s.status === "running" || s.status === "paused";
    override.follow(s.behaviour);
    const slotKey = `${live}|${s.control}`;
    if (slotKey !== drawn.slot) {
      drawn.slot = slotKey;
      keepFocus(slot, () => fill(slot, live ? override.form : null, live && s.control === "override" ? clear : null));
    }
    for (const control of slot.querySelectorAll("button, input, select")) control.disabled = connection === "lost" || hasEnded(s);
  }
  return { el, error, update };
}
