/*
 * A project: its designs, and a new design made from an uploaded character file (a
 * linkage-assembly document, FORMAT.md), from one of the bundled examples, or from a BVH
 * motion-capture file: pick the chain of joints from its hierarchy, the plane and the
 * frames of one cycle, see the chain move in a preview, and the service imports it
 * (docs/FABRICATION.md "BVH import"). Files are checked here first so that an obviously
 * wrong one is explained before it is sent.
 */
import * as api from '../api.js';
import { h, clear, field } from './dom.js';
import { describeError } from './errors.js';
import { showError, toast } from './notify.js';
import { when } from './format.js';
import { parseAssembly } from '../model/assembly.js';
import { parseBvh, chainBetween, chainProblem, projectChain } from '../model/bvh.js';
import { drawBvhPreview } from '../draw/bvh.js';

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
    const srcBvh = h('input', { type: 'radio', name: 'source', value: 'bvh', id: 'src-bvh' });
    const bvhFile = h('input', { type: 'file', name: 'bvh-file', accept: '.bvh' });
    const bvh = bvhForm();
    const status = h('p', { class: 'form-error', role: 'alert' });
    const preview = h('p', { class: 'muted', 'aria-live': 'polite' });
    const submit = h('button', { type: 'submit', class: 'primary' }, 'Create design');
    const form = h('form', { class: 'card', 'aria-labelledby': 'new-design-h' },
        h('h2', { id: 'new-design-h' }, 'New design'),
        h('fieldset', { class: 'source' }, h('legend', {}, 'Start from'),
            h('div', { class: 'radio' }, srcUpload, h('label', { for: 'src-upload' }, 'a character file')),
            field('Character file (linkage-assembly JSON)', file),
            h('div', { class: 'radio' }, srcExample, h('label', { for: 'src-example' }, 'a bundled example')),
            field('Example', example),
            h('div', { class: 'radio' }, srcBvh, h('label', { for: 'src-bvh' }, 'a BVH motion capture file')),
            field('Motion capture (BVH)', bvhFile), bvh.el),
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
        bvh.el.hidden = !srcBvh.checked || !bvh.loaded();
        if (srcBvh.checked) {
            const f = bvhFile.files && bvhFile.files[0];
            if (!f) return;
            if (f.size > 16 * 1024 * 1024) {
                status.textContent = describeError({ code: 'body_too_large' }, 'upload');
                return;
            }
            try {
                await bvh.load(await f.text(), f.name);
                bvh.el.hidden = false;
            } catch (e) {
                status.textContent = e.name === 'BvhError' ? `This BVH file cannot be read: ${e.message}.`
                    : describeError(e, 'bvh');
            }
            return;
        }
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
    bvhFile.addEventListener('change', () => { srcBvh.checked = true; check(); });
    srcUpload.addEventListener('change', check);
    srcExample.addEventListener('change', check);
    srcBvh.addEventListener('change', check);

    form.addEventListener('submit', async (ev) => {
        ev.preventDefault();
        status.textContent = '';
        submit.disabled = true;
        try {
            if (srcBvh.checked) {
                if (!bvh.loaded()) {
                    status.textContent = 'Choose a BVH file first.';
                    return;
                }
                const req = bvh.request(name.value.trim());
                if (req.problem) {
                    status.textContent = req.problem;
                    return;
                }
                const r = await api.createDesignFromBvh(id, req.body);
                toast(`Design “${r.design.name}” created from ${req.body.chain.length} joints of the BVH file.`);
                app.router.go(`#/designs/${r.design.id}`);
                return;
            }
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
            status.textContent = describeError(e, srcBvh.checked ? 'bvh' : 'upload');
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

/*
 * The BVH part of the form: the joints of the hierarchy to pick the chain from (a start
 * and an end joint fill in the path between them; single joints can be unticked, such as
 * helper bones), the plane, the cycle's frames (empty: the service finds the cycle) and
 * samples, and a preview canvas of the chain over the chosen frames.
 */
function bvhForm() {
    let doc = null, text = '', fileName = '';
    const info = h('p', { class: 'muted' });
    const from = h('select', { name: 'chain-from' });
    const to = h('select', { name: 'chain-to' });
    const joints = h('div', { class: 'bvh-joints', role: 'group', 'aria-label': 'Joints of the chain' });
    const plane = h('select', { name: 'plane' }, ...['auto', 'sagittal', 'frontal', 'transverse'].map((p) =>
        h('option', { value: p }, p === 'auto' ? 'auto (best fit)' : p)));
    const first = h('input', { type: 'number', name: 'frame-first', min: '0', step: '1', placeholder: 'auto' });
    const last = h('input', { type: 'number', name: 'frame-last', min: '0', step: '1', placeholder: 'auto' });
    const samples = h('input', { type: 'number', name: 'samples', min: '8', max: '2000', step: '1', value: '100' });
    const canvas = h('canvas', { class: 'bvh-preview', 'aria-label': 'Preview of the chain over the chosen frames' });
    const chainStatus = h('p', { class: 'hint', 'aria-live': 'polite' });
    const el = h('div', { class: 'bvh-box', hidden: true }, info,
        h('div', { class: 'bvh-row' }, field('Chain from', from), field('to', to)), joints,
        h('div', { class: 'bvh-row' }, field('Plane', plane), field('First frame', first), field('Last frame', last),
            field('Samples', samples)),
        chainStatus, canvas);

    const chain = () => [...joints.querySelectorAll('input[type=checkbox]')].filter((c) => c.checked).map((c) => c.value);

    /* The frame range typed in: {frames: [a, b]} or {} for auto, or {problem}. */
    function range() {
        const a = first.value.trim(), b = last.value.trim();
        if (!a && !b) return {};
        if (!a || !b) return { problem: 'Give both the first and the last frame of the cycle, or neither.' };
        const fa = Number(a), fb = Number(b);
        if (!Number.isInteger(fa) || !Number.isInteger(fb) || fa < 0 || fb >= doc.frames || fb < fa + 3)
            return { problem: `The cycle's frames must be whole numbers with 0 ≤ first, first + 3 ≤ last ≤ ${doc.frames - 1}.` };
        return { frames: [fa, fb] };
    }

    function redraw() {
        const names = chain();
        const problem = chainProblem(doc, names);
        const r = range();
        const dpr = window.devicePixelRatio || 1;
        const w = canvas.clientWidth || 400, hgt = canvas.clientHeight || 220;
        canvas.width = Math.round(w * dpr);
        canvas.height = Math.round(hgt * dpr);
        const ctx = canvas.getContext('2d');
        ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
        if (problem || r.problem) {
            chainStatus.textContent = problem ? `Chain: ${problem}.` : r.problem;
            drawBvhPreview(ctx, w, hgt, null);
            canvas.dataset.drawn = '0';
            return;
        }
        const frames = r.frames ? Array.from({ length: r.frames[1] - r.frames[0] + 1 }, (_, i) => r.frames[0] + i) : null;
        const pr = projectChain(doc, names, plane.value, frames);
        chainStatus.textContent = `${names.join(' → ')}: ${names.length - 1} bone${names.length === 2 ? '' : 's'}, ` +
            `${frames ? `frames ${frames[0]}–${frames[frames.length - 1]}` : `all ${doc.frames} frames (the service finds the cycle)`}, ` +
            `${(100 * pr.axes.outOfPlane).toFixed(1)} % out of plane.`;
        drawBvhPreview(ctx, w, hgt, pr.frames);
        canvas.dataset.drawn = String(Number(canvas.dataset.drawn || 0) + 1);
    }

    function fillPath() {
        const path = chainBetween(doc, from.value, to.value);
        if (!path) {
            chainStatus.textContent = `“${to.value}” does not descend from “${from.value}”.`;
            return;
        }
        for (const c of joints.querySelectorAll('input[type=checkbox]')) c.checked = path.includes(c.value);
        const firstOn = joints.querySelector('input:checked');
        if (firstOn) joints.scrollTop = firstOn.parentElement.offsetTop - joints.offsetTop - 4;
        redraw();
    }
    from.addEventListener('change', fillPath);
    to.addEventListener('change', fillPath);
    joints.addEventListener('change', redraw);
    for (const x of [plane, first, last]) x.addEventListener('change', redraw);

    return {
        el,
        loaded: () => !!doc,
        async load(t, name) {
            doc = null;
            const d = parseBvh(t);
            doc = d;
            text = t;
            fileName = name;
            const named = d.joints.map((j) => j.name);
            info.textContent = `${name}: ${d.joints.length} joints (${d.joints.filter((j) => j.endSite).length} end sites), ` +
                `${d.channels} channels, ${d.frames} frames at ${(1 / d.frameTime).toFixed(0)} fps.`;
            clear(from, named.map((n) => h('option', { value: n }, n)));
            clear(to, named.map((n) => h('option', { value: n }, n)));
            clear(joints, d.joints.map((j) => h('label', { style: { paddingLeft: `${j.depth * 12}px` } },
                h('input', { type: 'checkbox', name: 'chain-joint', value: j.name }), ` ${j.name}`)));
            first.max = last.max = String(d.frames - 1);
            el.hidden = false;
            redraw();
        },
        /* The service request for the form's state, or {problem}. */
        request(designName) {
            const names = chain();
            const problem = chainProblem(doc, names);
            if (problem) return { problem: `Chain: ${problem}.` };
            const r = range();
            if (r.problem) return { problem: r.problem };
            const n = Number(samples.value);
            if (!Number.isInteger(n) || n < 8 || n > 2000) return { problem: 'Samples must be a whole number from 8 to 2000.' };
            const body = { name: designName || fileName.replace(/\.bvh$/i, '') || 'motion capture', bvh: text,
                chain: names, plane: plane.value, samples: n };
            if (r.frames) body.frames = r.frames;
            return { body };
        },
    };
}
