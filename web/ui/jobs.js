/*
 * The jobs page: every optimization job of the caller's teams, queued, running and
 * finished, with its progress, a link to its design, and pause, resume and cancel for
 * the unfinished ones. Refreshed every two seconds while shown.
 */
import * as api from '../api.js';
import { h, clear } from './dom.js';
import { describeError } from './errors.js';
import { showError, toast } from './notify.js';
import { num, percent, when } from './format.js';
import { TERMINAL } from './jobwatch.js';

const STATE_WORDS = { queued: 'Queued', running: 'Running', paused: 'Paused', done: 'Finished',
    failed: 'Failed', cancelled: 'Cancelled' };

export function mountJobs(root) {
    const body = h('tbody');
    const note = h('p', { class: 'muted', 'aria-live': 'polite' });
    const table = h('table', { class: 'table jobs' },
        h('caption', { class: 'sr-only' }, 'Optimization jobs'),
        h('thead', {}, h('tr', {}, ['Job', 'Design', 'State', 'Progress', 'Best', 'Marker error', 'Queued', ''].map((c) => h('th', { scope: 'col' }, c)))),
        body);
    clear(root, h('div', { class: 'page' }, h('h1', {}, 'Jobs'),
        h('p', { class: 'lead' }, 'Global optimizations of your teams’ designs. Jobs run on the server; you can close the browser while they do.'),
        note, table));
    let timer = null;
    let stopped = false;
    const names = new Map(); /* design id -> name (or a promise of it) */

    function designName(id) {
        if (!names.has(id)) {
            names.set(id, `design ${id}`);
            api.design(id).then((r) => {
                names.set(id, r.design.name);
                for (const a of body.querySelectorAll(`a[data-design="${id}"]`)) a.textContent = r.design.name;
            }).catch(() => {});
        }
        return names.get(id);
    }

    function action(j, label, call, done) {
        return h('button', { type: 'button', 'aria-label': `${label} job ${j.id}`, onclick: async () => {
            try {
                await call(j.id);
                toast(`Job ${j.id} ${done}.`);
            } catch (e) {
                showError(e, 'job');
            }
            load();
        } }, label);
    }

    async function load() {
        try {
            const r = await api.jobs();
            const list = (r.jobs || []).slice().sort((a, b) => Number(b.id) - Number(a.id));
            note.textContent = list.length ? '' : 'No jobs yet. Queue one from a design’s Optimize panel.';
            clear(body, list.map((j) => {
                const p = j.progress || {};
                const frac = j.evals ? Math.min(1, (p.evaluations || 0) / j.evals) : 0;
                return h('tr', { 'data-job': j.id },
                    h('td', {}, j.id),
                    h('td', {}, h('a', { href: `#/designs/${j.design}`, 'data-design': j.design }, designName(j.design))),
                    h('td', {}, h('span', { class: `state state-${j.state}` }, STATE_WORDS[j.state] || j.state)),
                    h('td', {}, h('progress', { max: 1, value: j.state === 'done' ? 1 : frac, 'aria-label': `Job ${j.id} progress` }),
                        ` ${p.evaluations || 0} / ${j.evals || '?'}`),
                    h('td', {}, num(p.best)),
                    h('td', {}, percent(p.marker_rms)),
                    h('td', {}, when(j.created_at)),
                    h('td', { class: 'button-row' }, TERMINAL.has(j.state)
                        ? (j.result_step ? h('a', { href: `#/designs/${j.design}` }, 'open design') : '')
                        : [j.state === 'paused'
                            ? action(j, 'Resume', api.resumeJob, 'resumed')
                            : action(j, 'Pause', api.pauseJob, j.state === 'running' ? 'pauses after this generation' : 'paused'),
                        action(j, 'Cancel', api.cancelJob, 'cancelled')]));
            }));
        } catch (e) {
            note.textContent = describeError(e, 'optimize');
        }
        if (!stopped) timer = setTimeout(load, 2000);
    }
    load();
    return { unmount: () => { stopped = true; clearTimeout(timer); } };
}
