// After a finished session: the patient's survey, as a form until it is given, then in words
// with a button to change it.

import { fill, h } from "../dom.js";
import { surveyForm, surveySummary } from "../survey.js";

export function surveyPart({ parameters }, onSaved) {
  const el = h("section", { class: "card survey", hidden: true });
  let open = false;
  let drawn = "";
  function update({ session: s }) {
    const show = s.status === "finished";
    const key = `${show}|${JSON.stringify(s.survey)}|${open}`;
    if (key === drawn) return;
    drawn = key;
    el.hidden = !show;
    if (!show) return;
    if (!s.survey || open) {
      fill(
        el,
        surveyForm(s, parameters, (updated) => {
          open = false;
          onSaved(updated);
        }),
      );
      return;
    }
    const change = h("button", { type: "button" }, "Change the survey");
    change.addEventListener("click", () => {
      open = true;
      update({ session: s });
      el.querySelector("input").focus();
    });
    fill(
      el,
      h("h2", {}, "The patient's survey"),
      surveySummary(s.survey, parameters),
      h("p", { class: "hint" }, "The crosses on the time-per-level charts below mark these preferences."),
      change,
    );
  }
  return { el, update };
}
