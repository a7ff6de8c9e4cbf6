"""Typed numbers reach the server whole: on Enter or when the box loses focus, never one
keystroke at a time, and in any notation `Number()` reads ("2.5e1", "1e-3").

viser 1.1.1's number boxes (`add_number`, the box beside each slider, the three of a
vector) are Mantine NumberInputs that send their value on every keystroke: typing "5000"
ran 5, 50 and 500 first, and "e" was dropped as it was typed ("2.5e1" became 251). A
pause would cost every value its length in latency, and a slow typist's pause between
digits is longer than a quick one's before Enter, so the tab is told when a value is
done instead: a script (run once per tab, through `app.runtime.viser_compat.run_script`; where
that fails, the boxes keep viser's behaviour) listens on the window in the capture
phase, before React, for the events of those boxes:
- `input` while typing (and the browser's `change` as the box loses focus) is kept from
  React, so the box holds the raw text and nothing is sent; characters no number has
  are refused as they are typed.
- After each value it sends, react-number-format puts the caret back in a 0 ms timer; on a
  busy page that timer runs after the next keys (Chrome runs input before timers) and
  collapsed a selection made meanwhile: Ctrl+A, then the next value was typed after the old
  one ("20.220.3"), refused, and the value before stayed in force (the typing storm's CI
  failures, seen in the browser's log). Once a key or the mouse is pressed in a box, caret
  moves not made by a commit are ignored until the next commit.
- Enter or leaving the box commits: the text is parsed with `Number()`, written back as
  plain decimals (the box's formatter reads no exponent) and handed to React by a native
  value write and an `input` event, which sends it once. Text that is no number puts
  back what the box showed; Escape does too. The box's own blur handler is kept from
  React: it clamped to the slider's end, sending a value nobody typed.
Sliders' drags and the boxes' arrow keys are untouched.
"""

from __future__ import annotations

from app.runtime.viser_compat import run_script

SCRIPT = r"""(() => {
if (window.__typedValuesWhole) return;
window.__typedValuesWhole = true;
const BOX = 'input.mantine-NumberInput-input';
const writeValue = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, 'value').set;
const before = new WeakMap();  // what a box showed before typing into it
const typing = new WeakSet();  // boxes holding typed text React has not seen
let committing = false;
const touched = new WeakSet();  // boxes a key or the mouse was pressed in since their commit
const setSelection = HTMLInputElement.prototype.setSelectionRange;
HTMLInputElement.prototype.setSelectionRange = function (...range) {
  if (committing || !touched.has(this)) return setSelection.apply(this, range);
};
const isBox = (e) => e.target instanceof HTMLInputElement && e.target.matches(BOX);
const plain = (x) => {  // String(x) without an exponent: "1e-7" -> "0.0000001"
  const m = String(x).match(/^(-?)(\d+)(?:\.(\d+))?e([+-]\d+)$/);
  if (!m) return String(x);
  const [, sign, whole, fraction = ''] = m;
  const digits = whole + fraction, point = whole.length + Number(m[4]);
  if (point <= 0) return sign + '0.' + '0'.repeat(-point) + digits;
  if (point >= digits.length) return sign + digits + '0'.repeat(point - digits.length);
  return sign + digits.slice(0, point) + '.' + digits.slice(point);
};
const commit = (box) => {
  touched.delete(box);
  if (!typing.has(box)) return;
  typing.delete(box);
  const text = box.value.trim();
  const value = text === '' ? NaN : Number(text);
  if (!Number.isFinite(value)) {
    writeValue.call(box, before.get(box));  // React still holds that value
    return;
  }
  committing = true;
  try {
    writeValue.call(box, plain(value));
    box.dispatchEvent(new Event('input', {bubbles: true}));
  } finally {
    committing = false;
  }
};
window.addEventListener('beforeinput', (e) => {
  if (!isBox(e)) return;
  if (e.data && /[^0-9eE.+\-]/.test(e.data)) e.preventDefault();
}, true);
window.addEventListener('input', (e) => {
  if (!isBox(e) || committing) return;
  e.stopImmediatePropagation();
  typing.add(e.target);
}, true);
window.addEventListener('change', (e) => {  // the browser's, as the box loses focus
  if (isBox(e)) e.stopImmediatePropagation();
}, true);
window.addEventListener('focusin', (e) => {
  if (isBox(e)) before.set(e.target, e.target.value);
}, true);
window.addEventListener('mousedown', (e) => {
  if (isBox(e)) touched.add(e.target);
}, true);
window.addEventListener('keydown', (e) => {
  if (!isBox(e)) return;
  if (e.key !== 'Enter') touched.add(e.target);
  if (!typing.has(e.target)) return;
  const box = e.target;
  if (e.key === 'Enter') {
    commit(box);
    before.set(box, box.value);
  } else if (e.key === 'Escape') {
    typing.delete(box);
    writeValue.call(box, before.get(box));
  } else {
    e.stopImmediatePropagation();  // editing keys: the raw text is ours until it is done
  }
}, true);
window.addEventListener('focusout', (e) => {
  if (!isBox(e)) return;
  commit(e.target);
  e.stopImmediatePropagation();
}, true);
})();"""


def install(client) -> None:
    """Make the tab's number boxes send a typed value once, when it is done."""
    run_script(client, SCRIPT)
