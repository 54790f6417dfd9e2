// A group of radio buttons under its legend: how the page offers the protocol and the clock.

import { h, uid } from "../dom.js";

/** A fieldset of radios named `name`, the one with value `checked` chosen, each with an optional note. */
export function radios(name, options, checked, legend, hint) {
  return h(
    "fieldset",
    { class: "radios" },
    h("legend", {}, legend),
    hint ? h("p", { class: "hint" }, hint) : null,
    options.map(({ value, label, note }) => {
      const id = uid(name);
      return h(
        "div",
        { class: "radio" },
        h("input", { type: "radio", name, id, value, checked: value === checked }),
        h("label", { for: id }, label, note ? h("span", { class: "hint" }, ` ${note}`) : null),
      );
    }),
  );
}

/** The value of the checked radio named `name` inside `el` (undefined when none is). */
export const checkedValue = (el, name) => (el.querySelector(`input[name="${name}"]:checked`) || {}).value;
