// The robot's starting behaviour: the protocol's initial level of each parameter unless the
// clinician chooses otherwise, or where the earlier session (`from`) ended.

import { field, fill, h } from "../dom.js";
import { valueInput, valueText } from "../parameters.js";
import { behaviourText, spaceOf } from "../store.js";

/** The starting-behaviour fieldset, redrawn for the chosen `patient()` and `protocol()`. */
export function startChoice(from, { patient, protocol }) {
  const el = h("fieldset", { class: "start-from" });
  let space = [];

  async function refresh() {
    const p = patient();
    if (!p) {
      space = [];
      fill(el, h("legend", {}, "Starting behaviour"), h("p", { class: "hint" }, "Choose a patient first: their personality decides the robot's behaviours."));
      return;
    }
    space = await spaceOf(protocol().name, p.personality);
    const fromLevels = from && from.protocol === protocol().name ? Object.fromEntries(from.behaviour.map((b) => [b.name, b.level ?? b.value])) : null;
    fill(
      el,
      h("legend", {}, "Starting behaviour"),
      fromLevels
        ? h("p", { class: "hint" }, `Starting from where session ${from.id} ended: ${behaviourText(from.behaviour)}.`)
        : h("p", { class: "hint" }, "The protocol's initial behaviour unless you choose otherwise."),
      h(
        "div",
        { class: "row" },
        space.map((param) => {
          const select = valueInput(param, { name: `start-${param.name}`, blank: `Initial: ${valueText(param, param.initial)}`, dataset: { parameter: param.name } });
          if (fromLevels && fromLevels[param.name]) select.value = String(fromLevels[param.name]);
          return field(param.title, select, { apiField: `settings.start.${param.name}` });
        }),
      ),
    );
  }

  return {
    el,
    refresh,
    /** A start names every parameter: the ones left at "initial" take the protocol's initial level. */
    addTo(settings) {
      const chosen = [...el.querySelectorAll("[data-parameter]")].filter((select) => select.value);
      if (!chosen.length) return;
      settings.start = Object.fromEntries(space.map((param) => [param.name, param.initial]));
      for (const select of chosen) settings.start[select.dataset.parameter] = Number(select.value);
    },
  };
}
