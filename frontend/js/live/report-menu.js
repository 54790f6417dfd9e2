// The finished session's report, in every format the server makes (GET /api/report-formats):
// those a browser shows open in a new tab, the others download.

import { api } from "../api.js";
import { fill, h } from "../dom.js";
import { hasEnded } from "./session-state.js";

let formats = null;

/** The report formats, read once per page load. */
export function reportFormats() {
  if (!formats) {
    formats = api("GET", "/report-formats").then(
      (answer) => answer.items,
      (error) => {
        formats = null;
        throw error;
      },
    );
  }
  return formats;
}

export function reportMenuPart({ id }) {
  const el = h("div", { class: "report-link", hidden: true });
  let drawn = false;
  function update({ session }) {
    el.hidden = !hasEnded(session);
    if (el.hidden || drawn) return;
    drawn = true;
    const url = (format) => `/api/sessions/${id}/report?format=${format}`;
    reportFormats().then(
      (items) => {
        const opened = items.filter((f) => f.inline);
        const downloaded = items.filter((f) => !f.inline);
        fill(
          el,
          h("span", {}, "The session report: "),
          opened.flatMap((f, i) => [i ? " · " : "", h("a", { href: url(f.name), target: "_blank", rel: "noopener", "data-format": f.name }, `Open the report (${f.label})`)]),
          opened.length ? h("span", { class: "hint" }, " (opens in a new tab)") : null,
          downloaded.length ? " · download: " : null,
          downloaded.flatMap((f, i) => [i ? " · " : "", h("a", { href: url(f.name), download: "", "data-format": f.name }, f.label)]),
        );
      },
      (error) => {
        drawn = false;
        console.error(`The report formats could not be read: GET /api/report-formats failed (${error.message})`);
        fill(el, h("span", { class: "form-error" }, `The report links could not be made: ${error.message}`));
      },
    );
  }
  return { el, update };
}
