// Moving between pages: the address's hash names the page ("#/sessions/3").

export function navigate(hash) {
  if (location.hash === hash) window.dispatchEvent(new HashChangeEvent("hashchange"));
  else location.hash = hash;
}
