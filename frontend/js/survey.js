// The post-session survey (Tapus 2008 Sec. IV-B): stated preferred levels (or values, for a
// continuous parameter) and Likert ratings.

import { api, clearErrors, formError, showError } from "./api.js";
import { h, uid } from "./dom.js";
import { valueInput, valueText } from "./parameters.js";
import { SURVEY_RATINGS } from "./store.js";

const LIKERT = ["strongly disagree", "disagree", "somewhat disagree", "neither", "somewhat agree", "agree", "strongly agree"];

/** The survey form for a finished session; ``onSaved(session)`` gets the session as updated. */
export function surveyForm(session, parameters, onSaved) {
  const previous = session.survey || { preferred: {}, ratings: {} };
  const preferred = parameters.map((p) => {
    const name = uid(`pref-${p.name}`);
    if (p.entry.input !== "choice") {
      // A continuous parameter: the patient's preferred value, in the parameter's unit.
      const input = valueInput(p, { name, current: previous.preferred[p.name] ?? null, required: true, dataset: { apiField: `preferred.${p.name}` } });
      const id = uid("pref");
      input.id = id;
      // And, optionally, the closest and farthest values still acceptable (Mitsunaga 2008 Sec. III-C-4).
      const [was0, was1] = (previous.acceptable || {})[p.name] || [null, null];
      const from = valueInput(p, { name: `${name}-from`, current: was0, blank: "", dataset: { apiField: `acceptable.${p.name}` } });
      const to = valueInput(p, { name: `${name}-to`, current: was1, blank: "" });
      from.id = uid("from");
      to.id = uid("to");
      const what = p.title.toLowerCase();
      const box = h(
        "fieldset",
        { class: "radios preferred", dataset: { parameter: p.name } },
        h("legend", {}, `Preferred ${what}`),
        h(
          "div",
          { class: "choices" },
          h("label", { for: id, class: "visually-hidden" }, `Preferred ${what}`),
          input,
          h("span", { class: "hint" }, ` ${p.entry.hint}`),
        ),
        h(
          "div",
          { class: "choices" },
          h("label", { for: from.id }, "acceptable from"),
          from,
          h("label", { for: to.id }, "to"),
          to,
        ),
      );
      box.readValue = input.readValue;
      box.readInterval = () => {
        const pair = [from.readValue(), to.readValue()];
        return pair.every(Number.isFinite) ? pair : null;
      };
      return box;
    }
    const box = h(
      "fieldset",
      { class: "radios preferred", dataset: { parameter: p.name } },
      h("legend", {}, `Preferred ${p.title.toLowerCase()}`),
      h(
        "div",
        { class: "choices" },
        p.entry.choices.map((choice) => {
          const id = uid("pref");
          return h(
            "span",
            { class: "choice" },
            h("input", {
              type: "radio",
              name,
              id,
              value: choice.value,
              required: true,
              checked: previous.preferred[p.name] === choice.value,
              dataset: { apiField: `preferred.${p.name}` },
            }),
            h("label", { for: id }, choice.label),
          );
        }),
      ),
    );
    box.readValue = () => {
      const checked = box.querySelector("input:checked");
      return checked ? Number(checked.value) : NaN;
    };
    return box;
  });
  const ratings = SURVEY_RATINGS.map((item) => {
    const name = uid(`rate-${item}`);
    return h(
      "fieldset",
      { class: "likert", dataset: { rating: item } },
      h("legend", {}, `The robot was ${item}`),
      h(
        "div",
        { class: "choices" },
        LIKERT.map((words, k) => {
          const id = uid("rate");
          return h(
            "span",
            { class: "choice" },
            h("input", { type: "radio", name, id, value: k + 1, checked: previous.ratings[item] === k + 1 }),
            h("label", { for: id, title: words }, String(k + 1), h("span", { class: "visually-hidden" }, ` ${words}`)),
          );
        }),
      ),
    );
  });
  const submit = h("button", { type: "submit", class: "primary" }, "Save the survey");
  const form = h(
    "form",
    { class: "survey-form", novalidate: true, "aria-labelledby": "survey-title" },
    h("h2", { id: "survey-title" }, "After the session: the patient's survey"),
    h("p", { class: "hint" }, "Ask the patient which behaviour they preferred, and how much they agree that the robot was…"),
    h("div", { class: "preferred-grid" }, preferred),
    h(
      "p",
      { class: "hint likert-key" },
      "Ratings: 1 strongly disagree · 4 neither agree nor disagree · 7 strongly agree. Leave out any the patient does not answer.",
    ),
    h("div", { class: "likert-grid" }, ratings),
    h("div", { class: "actions" }, submit, formError()),
  );
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    const body = { preferred: {}, ratings: {} };
    const missing = [];
    parameters.forEach((p, i) => {
      const value = preferred[i].readValue();
      if (Number.isFinite(value)) body.preferred[p.name] = value;
      else missing.push(p.title.toLowerCase());
    });
    if (missing.length) {
      const box = form.querySelector(".form-error");
      box.textContent = `Choose the preferred ${missing.join(", ")}.`;
      box.hidden = false;
      preferred[parameters.findIndex((p) => !(p.name in body.preferred))].querySelector("input").focus();
      return;
    }
    parameters.forEach((p, i) => {
      const pair = preferred[i].readInterval ? preferred[i].readInterval() : null;
      if (pair) (body.acceptable = body.acceptable || {})[p.name] = pair;
    });
    SURVEY_RATINGS.forEach((item, i) => {
      const checked = ratings[i].querySelector("input:checked");
      if (checked) body.ratings[item] = Number(checked.value);
    });
    submit.disabled = true;
    try {
      const updated = await api("POST", `/sessions/${session.id}/survey`, body);
      onSaved(updated);
    } catch (error) {
      showError(form, error);
    } finally {
      submit.disabled = false;
    }
  });
  return form;
}

/** The recorded survey in words. */
export function surveySummary(survey, parameters) {
  const label = (p) => valueText(p, survey.preferred[p.name]);
  const rated = Object.entries(survey.ratings || {});
  return h(
    "div",
    { class: "survey-summary" },
    h(
      "dl",
      { class: "pairs" },
      parameters.map((p) => [h("dt", {}, `Preferred ${p.title.toLowerCase()}`), h("dd", {}, label(p))]),
    ),
    rated.length
      ? h("p", { class: "muted" }, "Ratings (1–7): ", rated.map(([k, v]) => `${k} ${v}`).join(", "))
      : h("p", { class: "muted" }, "No ratings given."),
  );
}
