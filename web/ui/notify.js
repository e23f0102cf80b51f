/*
 * Messages to the designer: toasts in a polite live region that fade after a while, and
 * errors in an assertive one that stay until dismissed. Messages are text only.
 */
import { h } from './dom.js';
import { describeError } from './errors.js';

let region = null;

function host() {
    if (!region) {
        region = document.getElementById('toasts');
        if (!region) {
            region = h('div', { id: 'toasts', class: 'toasts' });
            document.body.appendChild(region);
        }
    }
    return region;
}

/* Show `text`; kind 'info' fades after `ms`, 'error' stays until dismissed. */
export function toast(text, kind = 'info', ms = 3500) {
    const close = h('button', { class: 'toast-close', 'aria-label': 'Dismiss message',
        type: 'button' }, '×');
    const el = h('div', { class: `toast toast-${kind}`, role: kind === 'error' ? 'alert' : 'status' },
        h('span', { class: 'toast-text' }, text), close);
    close.addEventListener('click', () => el.remove());
    host().appendChild(el);
    if (kind !== 'error') setTimeout(() => el.remove(), ms);
    while (host().children.length > 3) host().firstChild.remove();
    return el;
}

/* Show an API or other error in designer words. */
export function showError(err, context) {
    console.warn('linkage-studio:', context || '', err && err.code, err && err.message);
    return toast(describeError(err, context), 'error');
}
