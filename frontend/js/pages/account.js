// The signed-in clinician's own account: a new password, and the authenticator app (TOTP).

import { api, clearErrors, formError, showError } from "../api.js";
import { field, fill, h } from "../dom.js";

function passwordInput(name, autocomplete) {
  return h("input", { name, type: "password", autocomplete, required: true, maxlength: 256 });
}

function passwordForm() {
  const current = passwordInput("current_password", "current-password");
  const fresh = passwordInput("new_password", "new-password");
  fresh.minLength = 8;
  const again = passwordInput("again", "new-password");
  const done = h("p", { class: "notice", role: "status", hidden: true });
  const button = h("button", { type: "submit", class: "primary" }, "Change password");
  const form = h(
    "form",
    { class: "card", "aria-labelledby": "password-title" },
    h("h2", { id: "password-title" }, "Password"),
    field("Current password", current, { apiField: "current_password" }),
    field("New password", fresh, { hint: "At least 8 characters.", apiField: "new_password" }),
    field("New password again", again),
    h("div", { class: "actions" }, button, formError()),
    done,
  );
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    clearErrors(form);
    done.hidden = true;
    if (fresh.value !== again.value) {
      showError(form, new Error("The two new passwords differ."), {});
      again.focus();
      return;
    }
    button.disabled = true;
    try {
      await api("POST", "/auth/password", { current_password: current.value, new_password: fresh.value });
      form.reset();
      done.textContent = "Password changed. Your sign-ins on other devices have ended.";
      done.hidden = false;
    } catch (error) {
      showError(form, error, { 403: current });
    } finally {
      button.disabled = false;
    }
  });
  return form;
}

function codeInput() {
  return h("input", {
    name: "code",
    inputmode: "numeric",
    autocomplete: "one-time-code",
    pattern: "[0-9 ]{6,7}",
    maxlength: 7,
    required: true,
  });
}

// The answer is the account, drawn anew (so the button stays off); a refusal frees it again.
function redrawOnSubmit(form, button, redraw, path, body, fields) {
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    button.disabled = true;
    try {
      redraw(await api("POST", path, body()));
    } catch (error) {
      showError(form, error, fields);
      button.disabled = false;
    }
  });
}

function totpSection(me, redraw) {
  const section = h("section", { class: "card", "aria-labelledby": "totp-title" }, h("h2", { id: "totp-title" }, "Authenticator app"));
  if (me.totp) {
    const password = passwordInput("password", "current-password");
    const code = codeInput();
    const button = h("button", { type: "submit" }, "Turn off");
    const form = h(
      "form",
      {},
      h("p", {}, "Signing in asks for the 6-digit code from your authenticator app. To turn this off, give your password and a current code."),
      field("Password", password),
      field("Code", code),
      h("div", { class: "actions" }, button, formError()),
    );
    redrawOnSubmit(form, button, redraw, "/auth/totp/disable", () => ({ password: password.value, code: code.value }), {});
    section.append(form);
    return section;
  }
  const start = h("button", { type: "button" }, "Set up an authenticator app");
  const box = h("div");
  start.addEventListener("click", async () => {
    start.disabled = true;
    let enrolment;
    try {
      enrolment = await api("POST", "/auth/totp");
    } catch (error) {
      fill(box, h("p", { class: "form-error", role: "alert" }, error.message));
      start.disabled = false;
      return;
    }
    const code = codeInput();
    const button = h("button", { type: "submit", class: "primary" }, "Turn on");
    const form = h(
      "form",
      {},
      h("p", {}, "Add this key to your authenticator app (type it, or open the link on the phone), then enter the code the app shows."),
      h("p", {}, "Key: ", h("code", { class: "secret" }, enrolment.secret)),
      h("p", {}, h("a", { href: enrolment.otpauth_uri }, "Open in an authenticator app")),
      field("Code", code),
      h("div", { class: "actions" }, button, formError()),
    );
    redrawOnSubmit(form, button, redraw, "/auth/totp/confirm", () => ({ code: code.value }), { 422: code });
    fill(box, form);
    code.focus();
  });
  section.append(
    h("p", {}, "Off: signing in takes your password alone. With an authenticator app, it also asks for a 6-digit code from your phone."),
    h("div", { class: "actions" }, start),
    box,
  );
  return section;
}

export async function render(view) {
  const me = await api("GET", "/auth/me");
  const holder = h("div");
  const redraw = (account) => fill(holder, totpSection(account, redraw));
  redraw(me);
  fill(view, h("h1", {}, "Your account"), h("p", { class: "lead" }, `Signed in as ${me.username} (${me.role}).`), passwordForm(), holder);
  return null;
}
