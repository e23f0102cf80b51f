/*
 * A few helpers for building the interface with the DOM directly: h() makes an element
 * with attributes, properties, listeners and children; clear() empties one. Text is
 * always set as text, never parsed as HTML.
 */

/*
 * h('button', {class: 'primary', onclick: fn, 'aria-label': 'Play'}, 'Play').
 * Keys starting with "on" add listeners; `class`, `for`, `aria-*`, `data-*`, `role`
 * and other strings become attributes; booleans toggle attributes; `value`, `checked`
 * and `disabled` are set as properties. Children may be strings, nodes, arrays, null.
 */
export function h(tag, attrs = {}, ...children) {
    const el = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
        if (v === undefined || v === null || v === false) continue;
        if (k.startsWith('on') && typeof v === 'function') el.addEventListener(k.slice(2), v);
        else if (k === 'value' || k === 'checked' || k === 'disabled' || k === 'selected') el[k] = v;
        else if (k === 'style' && typeof v === 'object') Object.assign(el.style, v);
        else el.setAttribute(k, v === true ? '' : String(v));
    }
    append(el, children);
    return el;
}

function append(el, children) {
    for (const c of children) {
        if (c === null || c === undefined || c === false) continue;
        if (Array.isArray(c)) append(el, c);
        else el.appendChild(c instanceof Node ? c : document.createTextNode(String(c)));
    }
}

/* Remove every child of `el` and append `children`. */
export function clear(el, ...children) {
    while (el.firstChild) el.removeChild(el.firstChild);
    append(el, children);
    return el;
}

/* A labelled form field: <label>text <input ...></label> with a stable id. */
let nextId = 1;
export function field(label, input, hint) {
    if (!input.id) input.id = `f${nextId++}`;
    const hintEl = hint ? h('small', { class: 'hint', id: `${input.id}-hint` }, hint) : null;
    if (hintEl) input.setAttribute('aria-describedby', hintEl.id);
    return h('div', { class: 'field' }, h('label', { for: input.id }, label), input, hintEl);
}

/* Whether keyboard focus is in a place where typed keys belong to the control. */
export function typingInto(target) {
    if (!target || !target.tagName) return false;
    const t = target.tagName;
    return t === 'INPUT' || t === 'TEXTAREA' || t === 'SELECT' || target.isContentEditable;
}

const ICONS = {
    play: 'M4 2.5v11l10-5.5z',
    pause: 'M3.5 2.5h3.5v11h-3.5zM9 2.5h3.5v11h-3.5z',
    prev: 'M3 2.5h2v11h-2zM14 2.5v11l-8.5-5.5z',
    next: 'M11 2.5h2v11h-2zM2 2.5v11l8.5-5.5z',
};

/* A 16x16 icon (decorative: the control carries the label). */
export function icon(name) {
    const ns = 'http://www.w3.org/2000/svg';
    const svg = document.createElementNS(ns, 'svg');
    svg.setAttribute('viewBox', '0 0 16 16');
    svg.setAttribute('class', 'icon');
    svg.setAttribute('aria-hidden', 'true');
    const path = document.createElementNS(ns, 'path');
    path.setAttribute('d', ICONS[name]);
    svg.appendChild(path);
    return svg;
}
