// The researcher's options behind "Advanced": learner, window, adaptation gate, what the learner
// starts from, clock and seed. Closed by default; the defaults suit a clinic session.

import { field, h } from "../dom.js";
import { gateChoice } from "./gate-choice.js";
import { learnerChoice } from "./learner-choice.js";
import { checkedValue, radios } from "./radios.js";

/** The advanced section, with `priorEl` (what the learner starts from) in its place. */
export function advancedSettings(learners, from, priorEl) {
  const learner = learnerChoice(learners, from);
  const gate = gateChoice();
  const windowSeconds = h("input", { type: "number", name: "window_seconds", min: 5, max: 1800, step: "any", required: true });
  const clock = radios(
    "clock",
    [
      { value: "live", label: "Live", note: "the server's clock: a real session with the patient" },
      { value: "simulated", label: "Simulated", note: "the client gives the time: demos, tests, replaying recorded data" },
    ],
    from ? from.clock : "live",
    "Clock",
  );
  const seed = h("input", { type: "number", name: "seed", min: 0, step: 1, inputmode: "numeric" });
  const el = h(
    "details",
    { class: "advanced" },
    h("summary", {}, "Advanced settings (research): learner, window, adaptation gate, clock, seed"),
    h("p", { class: "hint" }, "The defaults suit a clinic session with a patient; change them for a study or a demo."),
    learner.els,
    h(
      "div",
      { class: "row" },
      field("Window (seconds)", windowSeconds, {
        apiField: "settings.window_seconds",
        hint: "The robot may change its behaviour after each window, judged by the exercises in it.",
      }),
    ),
    gate.el,
    priorEl,
    clock,
    h("div", { class: "row" }, field("Random seed (optional)", seed, { apiField: "settings.seed", hint: "To reproduce a session exactly." })),
  );

  return {
    el,
    learner,
    clock: () => checkedValue(clock, "clock"),
    /** The window and gate follow the protocol (or the earlier session's window). */
    useProtocol(protocol, changed) {
      if (changed || windowSeconds.value === "") windowSeconds.value = from ? from.settings.window_seconds : protocol.window_seconds;
      gate.useProtocol(protocol, changed);
      learner.offer(protocol);
    },
    addTo(settings) {
      settings.window_seconds = Number(windowSeconds.value);
      gate.addTo(settings);
      learner.addTo(settings);
      if (seed.value !== "") settings.seed = Number(seed.value);
    },
    /** Open the section if the server found fault with a setting in it; whether it did. */
    revealInvalid() {
      if (!el.querySelector("[aria-invalid]")) return false;
      el.open = true;
      return true;
    },
  };
}
