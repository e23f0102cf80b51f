/*
 * A project: its designs, and a new design made from an uploaded character file (a
 * linkage-assembly document, FORMAT.md) or from one of the bundled examples. The file is
 * checked here first so that an obviously wrong one is explained before it is sent.
 */
import * as api from '../api.js';
import { h, clear, field } from './dom.js';
import { describeError } from './errors.js';
import { showError, toast } from './notify.js';
import { when } from './format.js';
import { parseAssembly } from '../model/assembly.js';

export function mountProject(root, params, app) {
    const id = params.project;
    const title = h('h1', {}, 'Project');
    const crumbs = h('nav', { class: 'crumbs', 'aria-label': 'Breadcrumb' }, h('a', { href: '#/teams' }, 'Teams'));
    const list = h('ul', { class: 'list', 'aria-label': 'Designs' });

    const name = h('input', { type: 'text', name: 'design-name', placeholder: 'taken from the file when empty' });
    const file = h('input', { type: 'file', name: 'character-file', accept: '.json,application/json' });
    const example = h('select', { name: 'example' }, h('option', { value: '' }, 'Choose an example…'));
    const srcUpload = h('input', { type: 'radio', name: 'source', value: 'upload', id: 'src-upload', checked: true });
    const srcExample = h('input', { type: 'radio', name: 'source', value: 'example', id: 'src-example' });
    const status = h('p', { class: 'form-error', role: 'alert' });
    const preview = h('p', { class: 'muted', 'aria-live': 'polite' });
    const submit = h('button', { type: 'submit', class: 'primary' }, 'Create design');
    const form = h('form', { class: 'card', 'aria-labelledby': 'new-design-h' },
        h('h2', { id: 'new-design-h' }, 'New design'),
        h('fieldset', { class: 'source' }, h('legend', {}, 'Start from'),
            h('div', { class: 'radio' }, srcUpload, h('label', { for: 'src-upload' }, 'a character file')),
            field('Character file (linkage-assembly JSON)', file),
            h('div', { class: 'radio' }, srcExample, h('label', { for: 'src-example' }, 'a bundled example')),
            field('Example', example)),
        field('Design name', name), preview, status, submit);

    let loaded = null; /* {doc, name} of the chosen source */

    async function readSource() {
        if (srcExample.checked) {
            if (!example.value) throw new Error('choose an example first');
            return api.example(example.value);
        }
        const f = file.files && file.files[0];
        if (!f) throw new Error('choose a character file first');
        if (f.size > 4 * 1024 * 1024) throw Object.assign(new Error('file too large'), { code: 'body_too_large' });
        return JSON.parse(await f.text());
    }

    async function check() {
        status.textContent = '';
        preview.textContent = '';
        loaded = null;
        try {
            const doc = await readSource();
            const m = parseAssembly(doc);
            loaded = { doc, model: m };
            const joints = m.motors.filter((x) => x.kind === 'joint').length;
            preview.textContent = `“${m.name}”: ${m.components.length} components, ${m.pins.length} pins, ` +
                `${joints} joint motors to replace, ${m.markers.length} markers.`;
        } catch (e) {
            if (!/first$/.test(e.message)) status.textContent = describeError(e, 'upload');
        }
    }
    file.addEventListener('change', () => { srcUpload.checked = true; check(); });
    example.addEventListener('change', () => { srcExample.checked = true; check(); });
    srcUpload.addEventListener('change', check);
    srcExample.addEventListener('change', check);

    form.addEventListener('submit', async (ev) => {
        ev.preventDefault();
        status.textContent = '';
        submit.disabled = true;
        try {
            if (!loaded) await check();
            if (!loaded) {
                if (!status.textContent) status.textContent = srcExample.checked
                    ? 'Choose an example first.' : 'Choose a character file first.';
                return;
            }
            const r = await api.createDesign(id, name.value.trim() || loaded.model.name, loaded.doc);
            toast(`Design “${r.design.name}” created.`);
            app.router.go(`#/designs/${r.design.id}`);
        } catch (e) {
            status.textContent = describeError(e, 'upload');
        } finally {
            submit.disabled = false;
        }
    });

    clear(root, h('div', { class: 'page' }, crumbs, title,
        h('div', { class: 'columns' },
            h('section', { 'aria-labelledby': 'designs-h' }, h('h2', { id: 'designs-h' }, 'Designs'), list),
            h('section', {}, form))));

    api.examples().then((r) => {
        for (const x of r.examples) example.appendChild(h('option', { value: x.file },
            `${x.name} — ${x.description} (${x.joint_motors} motors)`));
    }).catch((e) => showError(e, 'examples'));
    Promise.all([api.project(id), api.designs(id)]).then(([p, d]) => {
        title.textContent = p.project.name;
        const teamLink = h('a', { href: `#/teams/${p.project.team}` }, 'Team');
        crumbs.appendChild(document.createTextNode(' / '));
        crumbs.appendChild(teamLink);
        api.team(p.project.team).then((t) => { teamLink.textContent = t.team.name; }).catch(() => {});
        clear(list, ...(d.designs.length ? d.designs.map((x) => h('li', {},
            h('a', { href: `#/designs/${x.id}`, class: 'item-link' }, x.name),
            h('span', { class: 'muted' }, `version ${x.version} · ${when(x.updated_at)}`)))
            : [h('li', { class: 'empty' }, 'No designs yet: start one from a character file.')]));
    }).catch((e) => showError(e, 'project'));
    return {};
}
