// The review keys wherever focus is, and frames picked on the plots: run once per browser by
// app/ui/keys.py (viser's RunJavascriptMessage); CONFIG is filled in there.
//
// Keys. The viser client gives review hotkeys to the page, but a focused tab or slider takes
// the arrows first (a tab switch, or a slider step on top of the frame step), and the camera
// controls move the view on the arrows and W/A/S/D/Q/E. So every plain key the review uses is
// caught before anything else sees it and handed on, as a copy without its physical key
// code, to the page itself: the hotkeys match it by its key, the camera controls ignore it.
// Text fields (and an open dropdown) keep their keys, until Enter commits them.
//
// Plots. A click on a plot of the Statistics tab shows the frame under it: the frame slider's
// number box is set as if the reviewer had typed it.
(() => {
  const CONFIG = __CONFIG__;
  window.__tiptrack = CONFIG;
  if (window.__tiptrackInstalled) return;
  window.__tiptrackInstalled = true;

  const NAVIGATION = new Set(["ArrowLeft", "ArrowRight", "ArrowUp", "ArrowDown", "Home", "End", " ", "PageUp", "PageDown"]);
  const NOT_TEXT = new Set(["checkbox", "radio", "button", "submit", "reset", "range", "color", "file"]);

  const typing = (element) => {
    if (!element || !element.tagName) return false;
    if (element.isContentEditable || element.tagName === "TEXTAREA" || element.tagName === "SELECT") return true;
    if (element.tagName !== "INPUT") return false;
    if (NOT_TEXT.has((element.type || "text").toLowerCase())) return false;
    if (element.readOnly) return element.getAttribute("aria-expanded") === "true";  // an open dropdown
    return true;
  };
  const reviewKey = (event) =>
    !event.ctrlKey && !event.metaKey && !event.altKey && (NAVIGATION.has(event.key) || /^[a-z]$/i.test(event.key));

  const relay = (event) => {
    if (event.tiptrackCopy || !reviewKey(event) || typing(event.target)) return;
    event.preventDefault();
    event.stopImmediatePropagation();
    const copy = new KeyboardEvent(event.type, {
      key: event.key, shiftKey: event.shiftKey, repeat: event.repeat, bubbles: true, cancelable: true,
    });
    copy.tiptrackCopy = true;
    document.body.dispatchEvent(copy);
  };
  window.addEventListener("keydown", relay, true);
  window.addEventListener("keyup", relay, true);
  // Enter in a one-line field (the frame number, a window, the reason) commits it and gives the
  // keys back to the review, as a reviewer typing "13, Enter" and then "A" expects.
  window.addEventListener("keyup", (event) => {
    const field = event.target;
    if (event.key === "Enter" && field && field.tagName === "INPUT" && typing(field)) field.blur();
  }, true);

  const frameBox = () => {
    const slider = document.getElementById(window.__tiptrack.frameSlider);
    return slider && slider.parentElement ? slider.parentElement.querySelector("input:not([type=hidden])") : null;
  };
  const showFrame = (frame) => {
    const box = frameBox();
    if (!box) return;
    const setValue = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    setValue.call(box, String(frame));
    box.dispatchEvent(new Event("input", { bubbles: true }));
  };
  document.addEventListener("click", (event) => {
    const over = event.target.closest ? event.target.closest(".u-over") : null;
    if (!over) return;
    const slider = document.getElementById(window.__tiptrack.frameSlider);
    const thumb = slider ? slider.querySelector("[role=slider]") : null;
    const last = thumb ? Number(thumb.getAttribute("aria-valuemax")) : NaN;
    if (!Number.isFinite(last) || last <= 0) return;
    const rect = over.getBoundingClientRect();
    const fraction = Math.min(Math.max((event.clientX - rect.left) / rect.width, 0), 1);
    showFrame(Math.round(fraction * last));
  }, true);
})();
