// Moving between pages: the address's hash names the page ("#/sessions/3"), and what each role
// may open (docs/security.md, "who may do what"; the server refuses the rest with a 403).

export function navigate(hash) {
  if (location.hash === hash) window.dispatchEvent(new HashChangeEvent("hashchange"));
  else location.hash = hash;
}

const CLINICAL = ["sessions", "patients", "new", "study", "approach", "account"];
// A researcher reads the pseudonymous study data only (and keeps their own account); an
// admin also reads the audit log.
const SECTIONS = {
  admin: [...CLINICAL, "audit"],
  clinician: CLINICAL,
  researcher: ["study", "account"],
};
const HOMES = { researcher: "#/study" };

/** Whether ``role`` may open the navigation's ``section`` (a page of it). */
export function mayOpen(role, section) {
  return (SECTIONS[role] || []).includes(section);
}

/** Where ``role`` lands after signing in, and when the address names a page it may not open. */
export function homeOf(role) {
  return HOMES[role] || "#/";
}
