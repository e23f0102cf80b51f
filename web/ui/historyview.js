/*
 * The history panel: the step tree of the design as an indented list (model/history.js
 * treeRows), the current step highlighted, undo and redo buttons. Choosing a step makes
 * it current; a change made from there starts a branch.
 */
import { h, clear } from './dom.js';
import { percent } from './format.js';

/* A step's one-line description. */
export function stepLabel(node) {
    const s = node.summary || {};
    switch (node.kind) {
    case 'input':
        return 'Input character';
    case 'candidate':
        return `Replaced ${s.motor || 'a motor'}${s.a ? ` (${s.a} ↔ ${s.b})` : ''}`;
    case 'auxiliary':
        return `Auxiliary link${s.a ? ` (${s.a} ↔ ${s.b})` : ''}`;
    case 'optimized':
    case 'optimization':
    case 'optimize':
        return 'Optimized';
    case 'upload':
        if (s.shape) return `Shaped links${Number.isFinite(s.tension) ? ` (tension ${s.tension})` : ''}`;
        return 'Uploaded';
    default:
        return node.kind.charAt(0).toUpperCase() + node.kind.slice(1);
    }
}

export function stepDetail(node) {
    const s = node.summary || {};
    const parts = [];
    const err = s.step_marker_rms ?? s.marker_rms_after ?? s.marker_rms;
    if (Number.isFinite(err)) parts.push(`error ${percent(err)}`);
    if (s.shape && s.after && Number.isFinite(s.after.mean))
        parts.push(`tangent change ${s.after.mean.toFixed(2)} rad`);
    const left = node.motorsRemaining.length;
    parts.push(left ? `${left} motor${left === 1 ? '' : 's'} left` : 'no motors left');
    return parts.join(' · ');
}

export class HistoryView {
    constructor(container, handlers) {
        this.handlers = handlers;
        this.undoBtn = h('button', { type: 'button', onclick: () => handlers.onUndo(),
            'aria-keyshortcuts': 'Control+Z Z', title: 'Undo (Z or Ctrl/Cmd-Z)' }, '↶ Undo');
        this.redoBtn = h('button', { type: 'button', onclick: () => handlers.onRedo(),
            'aria-keyshortcuts': 'Control+Shift+Z Shift+Z', title: 'Redo (Shift-Z or Ctrl/Cmd-Shift-Z)' }, 'Redo ↷');
        this.list = h('ol', { class: 'steps', 'aria-label': 'Design steps' });
        clear(container, h('div', { class: 'button-row' }, this.undoBtn, this.redoBtn), this.list,
            h('p', { class: 'hint' }, 'Choose any step to go back to it; a change made there starts a new branch.'));
    }

    render(history, busy = false) {
        this.undoBtn.disabled = busy || !history.canUndo();
        this.redoBtn.disabled = busy || !history.canRedo();
        const rows = history.rows();
        clear(this.list, rows.map((r) => {
            const b = h('button', { type: 'button', class: `step${r.current ? ' current' : ''}${r.onPath ? ' on-path' : ''}`,
                'aria-current': r.current ? 'step' : null, 'data-step': r.id, disabled: busy,
                style: { paddingLeft: `${8 + r.indent * 16}px` },
                onclick: () => { if (!r.current) this.handlers.onSelect(r.id); } },
            h('span', { class: 'step-glyph', 'aria-hidden': 'true' }, r.branchStart ? '↳' : r.current ? '●' : '○'),
            h('span', { class: 'step-text' },
                h('span', { class: 'step-label' }, `${stepLabel(r.node)}`),
                h('span', { class: 'step-detail' }, stepDetail(r.node))));
            return h('li', {}, b);
        }));
        /* Keep the current step in sight by scrolling the list alone, not the page. */
        const cur = this.list.querySelector('.current');
        if (cur) {
            const li = cur.parentElement;
            const top = li.offsetTop - this.list.offsetTop;
            if (top < this.list.scrollTop) this.list.scrollTop = top;
            else if (top + li.offsetHeight > this.list.scrollTop + this.list.clientHeight)
                this.list.scrollTop = top + li.offsetHeight - this.list.clientHeight;
        }
    }
}
