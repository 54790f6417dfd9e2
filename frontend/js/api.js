// The public API over HTTP, as every other client uses it; the sign-in cookie does the auth.
// X-Attune-CSRF: a page of another origin cannot send this header, so the server knows that a
// cookie-signed request that changes something came from this dashboard (docs/security.md).

import { h } from "./dom.js";

export class ApiError extends Error {
  constructor(status, detail, errors = []) {
    super(detail);
    this.status = status;
    this.detail = detail;
    this.errors = errors; // [{field, message}] for a 422 on the request's fields
    this.data = null; // the whole answer, e.g. a sign-in's {"second_factor": "totp"}
  }
}

let onSignedOut = () => {};

/** What to do when a request says the sign-in has ended (401). */
export function whenSignedOut(handler) {
  onSignedOut = handler;
}

/** Pydantic's "Value error, ..." prefix says nothing to a clinician. */
export function plain(message) {
  return String(message || "").replace(/^Value error, /, "");
}

function detailOf(status, data, statusText) {
  if (data && typeof data.detail === "string") return plain(data.detail);
  if (data && Array.isArray(data.detail)) return data.detail.map((d) => plain(d.msg)).join("; ");
  if (status >= 500) return `The server failed (${status} ${statusText}). Try again; if it keeps failing, the server log says why.`;
  return `The server answered ${status} ${statusText}.`;
}

/** api("POST", "/patients", {code}) -> the JSON answer; throws ApiError with the server's words. */
export async function api(method, path, body, { form } = {}) {
  const init = { method, credentials: "same-origin", headers: { Accept: "application/json", "X-Attune-CSRF": "1" } };
  if (form) {
    init.body = new URLSearchParams(form);
  } else if (body !== undefined) {
    init.headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(`/api${path}`, init);
  } catch {
    throw new ApiError(0, "The server does not answer. Check that it is running, then try again.");
  }
  if (response.status === 204) return null;
  const text = await response.text();
  let data = null;
  try {
    data = text ? JSON.parse(text) : null;
  } catch {
    data = null;
  }
  if (!response.ok) {
    const error = new ApiError(
      response.status,
      detailOf(response.status, data, response.statusText),
      (data && data.errors) || [],
    );
    error.data = data;
    if (response.status === 401 && path !== "/auth/token") onSignedOut(error);
    throw error;
  }
  return data;
}

/** Clear the errors a form shows. */
export function clearErrors(form) {
  for (const el of form.querySelectorAll(".field-error, .form-error")) {
    el.hidden = true;
    el.textContent = "";
  }
  for (const el of form.querySelectorAll("[aria-invalid]")) el.removeAttribute("aria-invalid");
}

function showAt(input, message) {
  const slot = document.getElementById(`${input.id}-error`);
  input.setAttribute("aria-invalid", "true");
  if (slot) {
    slot.textContent = slot.textContent ? `${slot.textContent} ${message}` : message;
    slot.hidden = false;
  }
}

/**
 * Show an API error next to what caused it: each field error at the input whose data-api-field
 * names it, anything else in the form's own error box. ``causes`` maps a status to the input
 * that a bare detail is about (e.g. {409: codeInput}), or is a function (error) -> input or null.
 */
export function showError(form, error, causes = {}) {
  clearErrors(form);
  const box = form.querySelector(".form-error");
  const leftover = [];
  const errors = error instanceof ApiError ? error.errors : [];
  for (const { field, message } of errors) {
    const input = form.querySelector(`[data-api-field="${CSS.escape(field)}"]`);
    if (input) showAt(input, plain(message));
    else leftover.push(plain(message));
  }
  let cause = null;
  if (error instanceof ApiError) cause = typeof causes === "function" ? causes(error) : causes[error.status];
  if (!errors.length && cause) {
    showAt(cause, error.message);
    cause.focus();
    return;
  }
  if (!errors.length) leftover.push(error.message);
  if (box && leftover.length) {
    box.textContent = leftover.join(" ");
    box.hidden = false;
  }
  const first = form.querySelector("[aria-invalid]");
  if (first) first.focus();
}

/** The form-level error box, placed beside the form's submit button. */
export function formError() {
  return h("p", { class: "form-error", role: "alert", hidden: true });
}

/** Show an error in a standalone box (not tied to a form). */
export function showIn(box, error) {
  box.textContent = error instanceof Error ? error.message : String(error);
  box.hidden = false;
}
