// Patients: find one by clinic code, register a new one (a code, never a name).

import { api, clearErrors, formError, showError } from "../api.js";
import { debounce, day, field, fill, h } from "../dom.js";
import { navigate } from "../nav.js";

function personalityText(p) {
  return p.personality ? p.personality : h("span", { class: "muted" }, "no intake yet");
}

function table(patients, search) {
  if (!patients.length) {
    return h(
      "p",
      { class: "empty" },
      search ? `No patient code contains “${search}”.` : "No patients yet: add the first one above.",
    );
  }
  return h(
    "div",
    { class: "table-wrap" },
    h(
      "table",
      {},
      h("caption", { class: "visually-hidden" }, "Patients, newest first"),
      h(
        "thead",
        {},
        h(
          "tr",
          {},
          ["Code", "Birth year", "Personality", "Registered", ""].map((t) =>
            h("th", { scope: "col" }, t || h("span", { class: "visually-hidden" }, "Actions")),
          ),
        ),
      ),
      h(
        "tbody",
        {},
        patients.map((p) =>
          h(
            "tr",
            {},
            h("th", { scope: "row" }, h("a", { href: `#/patients/${p.id}` }, p.code)),
            h("td", {}, p.birth_year ?? "—"),
            h("td", {}, personalityText(p)),
            h("td", {}, day(p.created_at)),
            h(
              "td",
              { class: "row-actions" },
              p.personality
                ? h(
                    "a",
                    { href: `#/sessions/new?patient=${p.id}`, "aria-label": `New session for ${p.code}` },
                    "New session",
                  )
                : h("a", { href: `#/patients/${p.id}`, "aria-label": `Record intake of ${p.code}` }, "Record intake"),
            ),
          ),
        ),
      ),
    ),
  );
}

export async function render(view, _params, query) {
  const search = h("input", {
    type: "search",
    name: "search",
    maxlength: 32,
    autocomplete: "off",
    value: query.get("q") || "",
  });
  const list = h("div", { "aria-live": "polite" });
  const code = h("input", {
    name: "code",
    required: true,
    maxlength: 32,
    pattern: "[A-Za-z0-9._\\-]{1,32}",
    autocomplete: "off",
    placeholder: "P-0012",
  });
  const birthYear = h("input", {
    name: "birth_year",
    type: "number",
    min: 1900,
    max: new Date().getFullYear(),
    step: 1,
    inputmode: "numeric",
  });
  const add = h(
    "form",
    { class: "card inline-form", "aria-labelledby": "add-title", novalidate: true },
    h("h2", { id: "add-title" }, "Add a patient"),
    h(
      "div",
      { class: "row" },
      field("Clinic code", code, {
        apiField: "code",
        hint: "Pseudonymous: letters, digits, - _ . (up to 32). Never a name.",
      }),
      field("Birth year (optional)", birthYear, { apiField: "birth_year" }),
    ),
    h("div", { class: "actions" }, h("button", { type: "submit", class: "primary" }, "Add patient"), formError()),
  );
  add.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(add);
    const body = { code: code.value.trim() };
    if (birthYear.value !== "") body.birth_year = Number(birthYear.value);
    try {
      const created = await api("POST", "/patients", body);
      navigate(`#/patients/${created.id}`);
    } catch (error) {
      showError(add, error, { 409: code, 422: code });
    }
  });

  view.append(
    h("div", { class: "page-head" }, h("h1", {}, "Patients")),
    h(
      "section",
      { class: "card", "aria-labelledby": "list-title" },
      h("h2", { id: "list-title" }, "Find a patient"),
      h("div", { class: "search-field" }, field("Search by code", search, { hint: "Part of a code, any case." })),
      list,
    ),
    add,
  );

  let asked = 0;
  async function load() {
    const mine = ++asked;
    const term = search.value.trim();
    const path = term ? `/patients?search=${encodeURIComponent(term)}` : "/patients";
    try {
      const patients = await api("GET", path);
      if (mine === asked) fill(list, table(patients, term));
    } catch (error) {
      if (mine === asked) fill(list, h("p", { class: "form-error", role: "alert" }, error.message));
    }
  }
  search.addEventListener("input", debounce(load, 200));
  await load();
  return null;
}
