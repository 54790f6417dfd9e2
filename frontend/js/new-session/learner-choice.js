// The learner, what it does, and the options only it has: PGRL's trials and step length,
// Thompson sampling's gentle steps.

import { field, h, uid } from "../dom.js";

/** The learner field: the earlier session's learner, else Thompson sampling if offered. */
export function learnerChoice(learners, from) {
  const select = h(
    "select",
    { name: "learner" },
    learners.map((l) => h("option", { value: l.name }, l.name)),
  );
  select.value = from ? from.learner : learners.some((l) => l.name === "thompson") ? "thompson" : learners[0].name;
  const about = h("p", { class: "hint" });
  const perturbations = h("input", { type: "number", name: "perturbations", min: 1, max: 20, step: 1, value: 3 });
  const eta = h("input", { type: "number", name: "eta", min: 0.1, max: 10, step: "any", value: 1 });
  const gentle = h("input", { type: "checkbox", name: "gentle", id: uid("gentle") });
  const pgrlFields = h(
    "div",
    { class: "row" },
    field("Trials per iteration", perturbations, { apiField: "settings.perturbations" }),
    field("Step length (epsilons)", eta, { apiField: "settings.eta" }),
  );
  const thompsonFields = h(
    "div",
    { class: "check" },
    gentle,
    h("label", { for: gentle.id }, "Gentle: move each parameter at most one level per window"),
  );

  /** Offer only the learners that can search `protocol`'s parameters (its `learners`). */
  function offer(protocol) {
    const usable = learners.filter((l) => !protocol.learners || protocol.learners.includes(l.name));
    const kept = usable.some((l) => l.name === select.value) ? select.value : null;
    select.replaceChildren(...usable.map((l) => h("option", { value: l.name }, l.name)));
    select.value = kept || (usable.some((l) => l.name === "thompson") ? "thompson" : usable[0].name);
    sync();
  }

  function sync() {
    const l = learners.find((x) => x.name === select.value);
    about.textContent = l ? `${l.name}: ${l.summary}` : "";
    pgrlFields.hidden = select.value !== "pgrl";
    thompsonFields.hidden = select.value !== "thompson";
  }
  select.addEventListener("change", sync);
  sync();

  return {
    els: [h("div", { class: "row" }, h("div", { class: "field" }, field("Learner", select, { apiField: "learner" }), about)), pgrlFields, thompsonFields],
    name: () => select.value,
    offer,
    /** Call `handler` after the learner's own options have followed a change. */
    onChange(handler) {
      select.addEventListener("change", handler);
    },
    /** The chosen learner's options that the clinician filled in. */
    addTo(settings) {
      if (select.value === "pgrl") {
        if (perturbations.value !== "") settings.perturbations = Number(perturbations.value);
        if (eta.value !== "") settings.eta = Number(eta.value);
      }
      if (select.value === "thompson" && gentle.checked) settings.gentle = true;
    },
  };
}
