// The audit log, for admins: whether its hash chain is intact, and its entries, newest first.

import { api, showIn } from "../api.js";
import { fill, h, zoned } from "../dom.js";

const PAGE = 100;

function verdictOf(result) {
  if (result.intact) {
    return h("p", { class: "notice", role: "status" }, `Chain intact: ${result.entries} entries, each hashing the one before.`);
  }
  return h(
    "p",
    { class: "form-error", role: "alert" },
    `The chain is broken at entry ${result.broken_at}: ${result.reason}. The ${result.entries} entries before it hold; ` +
      "the log may have been altered outside Attune (run attune audit verify on the server).",
  );
}

function row(entry) {
  const detail = Object.keys(entry.detail).length ? JSON.stringify(entry.detail) : "";
  return h(
    "tr",
    {},
    h("th", { scope: "row" }, String(entry.seq)),
    h("td", {}, zoned(entry.at)),
    h("td", {}, entry.actor),
    h("td", {}, entry.action),
    h("td", {}, entry.target ?? "—"),
    h("td", { class: entry.outcome === "ok" ? "" : "warn" }, entry.outcome),
    h("td", {}, entry.client ?? "—"),
    h("td", { class: "muted" }, detail),
  );
}

export async function render(view) {
  const status = h("div", { "aria-live": "polite" }, h("p", { class: "muted" }, "Checking the chain…"));
  const body = h("tbody");
  const error = h("p", { class: "form-error", role: "alert", hidden: true });
  const more = h("button", { type: "button", hidden: true }, "Older entries");
  let cursor = null;

  async function load() {
    more.disabled = true;
    try {
      const page = await api("GET", `/audit?limit=${PAGE}${cursor ? `&cursor=${cursor}` : ""}`);
      body.append(...page.items.map(row));
      cursor = page.next_cursor;
      more.hidden = cursor === null;
    } catch (failure) {
      showIn(error, failure);
    } finally {
      more.disabled = false;
    }
  }

  more.addEventListener("click", load);
  fill(
    view,
    h("h1", {}, "Audit log"),
    h(
      "p",
      { class: "lead" },
      "Sign-ins (failed ones too), sign-outs, reads of patient data, exports, imports, overrides, new sessions and account changes.",
    ),
    status,
    error,
    h(
      "div",
      { class: "table-wrap" },
      h(
        "table",
        {},
        h("caption", { class: "visually-hidden" }, "Audit entries, newest first"),
        h(
          "thead",
          {},
          h("tr", {}, ["#", "When", "Who", "Action", "Target", "Outcome", "From", "Detail"].map((t) => h("th", { scope: "col" }, t))),
        ),
        body,
      ),
    ),
    h("div", { class: "actions" }, more),
  );
  await load();
  try {
    fill(status, verdictOf(await api("GET", "/audit/verify")));
  } catch (failure) {
    fill(status);
    showIn(error, failure);
  }
  return null;
}
