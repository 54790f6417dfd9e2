// Signing in: the server answers with an HttpOnly cookie that every later request carries.

import { api, clearErrors, formError, showError } from "../api.js";
import { field, h } from "../dom.js";

export function render(view, { next, notice, onSignedIn }) {
  const username = h("input", { name: "username", autocomplete: "username", required: true, autofocus: true });
  const password = h("input", {
    name: "password",
    type: "password",
    autocomplete: "current-password",
    required: true,
  });
  // Asked for only when the server says this account needs it (an authenticator app).
  const code = h("input", {
    name: "totp",
    inputmode: "numeric",
    autocomplete: "one-time-code",
    pattern: "[0-9 ]{6,7}",
    maxlength: 7,
  });
  const codeField = field("Code from your authenticator app", code, { hint: "6 digits; a new one every 30 seconds." });
  codeField.hidden = true;
  const button = h("button", { type: "submit", class: "primary" }, "Sign in");
  const form = h(
    "form",
    { class: "card sign-in", "aria-labelledby": "sign-in-title" },
    h("h1", { id: "sign-in-title" }, "Attune"),
    h("p", { class: "lead" }, "Clinician dashboard for robot-assisted rehabilitation sessions."),
    notice ? h("p", { class: "notice", role: "status" }, notice) : null,
    field("Username", username),
    field("Password", password),
    codeField,
    h("div", { class: "actions" }, button, formError()),
  );
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    button.disabled = true;
    try {
      const sent = { username: username.value.trim(), password: password.value };
      if (!codeField.hidden) sent.totp = code.value.replace(/\s/g, "");
      const signedIn = await api("POST", "/auth/token", undefined, { form: sent });
      let account;
      try {
        account = await api("GET", "/auth/me");
      } catch (error) {
        if (error.status !== 401) throw error;
        // The password was right but the browser did not keep the sign-in cookie.
        throw new Error(
          signedIn.connection_warning ??
          "The password is right, but this browser did not keep the sign-in cookie: the server " +
            "sends it over HTTPS only. Open the dashboard with https://, or (on a trusted network " +
            "only) start the server with ATTUNE_COOKIE_SECURE=false.",
        );
      }
      await onSignedIn(account, next);
    } catch (error) {
      if (error.data?.second_factor === "totp" && codeField.hidden) {
        codeField.hidden = false;
        code.required = true;
        clearErrors(form);
        code.focus();
        return;
      }
      if (!codeField.hidden && error.status === 401) {
        showError(form, error, { 401: code });
        code.select();
        return;
      }
      showError(form, error, { 401: password });
      password.select();
    } finally {
      button.disabled = false;
    }
  });
  view.append(h("div", { class: "sign-in-page" }, form));
  username.focus();
  return null;
}
