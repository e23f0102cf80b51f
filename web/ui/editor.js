/*
 * The design editor: the canvas of the current step playing its motion, motor
 * replacement by clicks (a motor, then optionally the two components to join) with the
 * candidate gallery and its overlay on the canvas, the history tree with undo, redo and
 * branching, the sigma_min plot, optimization jobs, link shaping (curves with a global
 * tension), the depth layers as colours with their legend, and export.
 *
 * State lives here and flows one way: API answers set the design, its parsed model,
 * motion and step tree; the render loop draws from them every animation frame while
 * playing (or when something changed); handlers turn clicks and keys into API calls.
 * Changes carry the design version they were based on; a 409 from the service shows the
 * conflict banner and keeps the designer's selection and typed input.
 */
import * as api from '../api.js';
import { h, clear, typingInto } from './dom.js';
import { describeError } from './errors.js';
import { showError, toast } from './notify.js';
import { percent, sigma } from './format.js';
import { CanvasController } from './canvas.js';
import { Gallery } from './gallery.js';
import { HistoryView } from './historyview.js';
import { Timeline } from './timeline.js';
import { OptimizePanel } from './optimize.js';
import { parseAssembly, sceneGeometry, modelLayers, shapedCount } from '../model/assembly.js';
import { unwrapMotion, poseAt, targetPaths, motionBounds, lowPoints, wrapTime, minimum } from '../model/motion.js';
import { candidateView } from '../model/candidate.js';
import { History } from '../model/history.js';
import { planDyad, dyadJoint } from '../model/auxiliary.js';
import { hitTest } from '../geom/hit.js';
import { toScreen, toWorldLength, visibleBounds } from '../geom/view.js';
import { transform, untransform } from '../geom/vec.js';
import { drawScene } from '../draw/scene.js';
import { colors, layerStyle } from '../draw/style.js';

const CYCLE_SECONDS = 4;
const CANDIDATES = 6;
const HIT_PX = 10;

export function mountEditor(root, params, app) {
    const ed = new Editor(root, params.design, app);
    return { unmount: () => ed.destroy() };
}

/* Instrumentation the browser tests read: timings and frame statistics. */
function instruments() {
    if (!window.linkageStudio) window.linkageStudio = {};
    const ls = window.linkageStudio;
    ls.timings = ls.timings || [];
    return ls;
}

class Editor {
    constructor(root, id, app) {
        this.root = root;
        this.id = id;
        this.app = app;
        this.design = null;
        this.model = null;
        this.motion = null;
        this.targets = {};
        this.history = new History({ steps: [] });
        this.t = 0;
        this.playing = false;
        this.speed = 1;
        this.selection = { motor: null, a: null, b: null };
        this.hover = { motor: null, component: null };
        this.hoverCandidate = null;
        this.items = [];
        this.searchSeq = 0;
        this.pendingTiming = null;
        this.busy = false;
        this.conflict = null;
        this.aux = null; /* an auxiliary link being placed: {a, qa, b, qb, plan} */
        this.showLayers = false; /* colour the components by depth layer */
        this.geometry = null;
        this.dirty = true;
        this.galleryDirty = false;
        this.stats = { frames: 0, drawMs: 0, since: performance.now(), maxGap: 0, last: 0 };
        this.build();
        this.keyHandler = (e) => this.key(e);
        document.addEventListener('keydown', this.keyHandler);
        this.raf = requestAnimationFrame((t) => this.frame(t));
        const ls = instruments();
        ls.editor = this;
        this.load();
    }

    destroy() {
        this.destroyed = true;
        cancelAnimationFrame(this.raf);
        document.removeEventListener('keydown', this.keyHandler);
        this.canvasCtl.destroy();
        this.optimize.destroy();
        if (this.resizeObs) this.resizeObs.disconnect();
        if (this.searchAbort) this.searchAbort.abort();
        const ls = instruments();
        if (ls.editor === this) ls.editor = null;
    }

    /* ------------------------------------------------------------------ layout */

    build() {
        this.title = h('h1', { class: 'design-title' }, 'Design');
        this.versionEl = h('span', { class: 'muted version' });
        this.crumbs = h('nav', { class: 'crumbs', 'aria-label': 'Breadcrumb' }, h('a', { href: '#/teams' }, 'Teams'));
        const fitBtn = h('button', { type: 'button', onclick: () => this.fit(), 'aria-keyshortcuts': 'F', title: 'Fit to view (F)' }, 'Fit');
        const zin = h('button', { type: 'button', 'aria-label': 'Zoom in', title: 'Zoom in (+)', onclick: () => this.canvasCtl.zoomBy(1.25) }, '+');
        const zout = h('button', { type: 'button', 'aria-label': 'Zoom out', title: 'Zoom out (−)', onclick: () => this.canvasCtl.zoomBy(0.8) }, '−');
        this.layerBtn = h('button', { type: 'button', class: 'layer-toggle', 'aria-pressed': 'false', hidden: true,
            title: 'Colour the parts by depth layer (L)', 'aria-keyshortcuts': 'L', onclick: () => this.toggleLayers() }, 'Layers');
        this.layerLegend = h('ul', { class: 'legend layer-legend', 'aria-label': 'Depth layers', hidden: true });
        const legend = this.roleLegend = h('ul', { class: 'legend', 'aria-label': 'Legend' },
            h('li', {}, h('span', { class: 'swatch dot', style: { background: colors.motor } }), 'motor'),
            h('li', {}, h('span', { class: 'swatch line', style: { background: colors.target } }), 'target path'),
            h('li', {}, h('span', { class: 'swatch line', style: { background: colors.design } }), 'current motion'),
            h('li', {}, h('span', { class: 'swatch line', style: { background: colors.candidate } }), 'candidate'));
        this.banner = h('div', { class: 'banner', role: 'alert', hidden: true });
        this.canvas = h('canvas', { class: 'design-canvas', tabindex: 0,
            'aria-label': 'Design canvas. Drag to pan, scroll or pinch to zoom, + and − zoom, F fits. Red dots are motors: click one to see links that can replace it, then optionally click two components for the link to join.' });
        this.canvasTip = h('div', { class: 'canvas-tip', 'aria-hidden': 'true' });
        const timelineEl = h('div', { class: 'timeline', role: 'group', 'aria-label': 'Animation' });
        const plotEl = h('div', { class: 'plot' });
        this.galleryEl = h('div', { class: 'gallery-body' });
        const gallery = h('section', { class: 'gallery', 'aria-labelledby': 'gallery-h' },
            h('h2', { id: 'gallery-h', class: 'sr-only' }, 'Candidate links'), this.galleryEl);

        /* Side panel. */
        this.motorStatus = h('p', { class: 'motor-status', 'aria-live': 'polite' });
        this.motorList = h('div', { class: 'motor-list', role: 'group', 'aria-label': 'Motors to replace' });
        this.pickA = h('select', { 'aria-label': 'First component for the link' });
        this.pickB = h('select', { 'aria-label': 'Second component for the link' });
        this.pairBtn = h('button', { type: 'button', onclick: () => this.pickPair() }, 'Search this pair');
        this.allBtn = h('button', { type: 'button', onclick: () => { this.selection.a = this.selection.b = null; this.search(); } }, 'All pairs');
        const clearBtn = h('button', { type: 'button', class: 'link', onclick: () => this.clearSelection(), 'aria-keyshortcuts': 'Escape' }, 'Clear selection');
        this.pairRow = h('div', { class: 'pair-row' }, this.pickA, h('span', { 'aria-hidden': 'true' }, '↔'), this.pickB);
        const motorsSec = h('section', { class: 'panel', 'aria-labelledby': 'motors-h' },
            h('h2', { id: 'motors-h' }, 'Replace a motor'), this.motorStatus, this.motorList,
            h('div', { class: 'pair', role: 'group', 'aria-label': 'Components the link joins' },
                h('p', { class: 'hint' }, 'Link between (optional):'), this.pairRow,
                h('div', { class: 'button-row' }, this.pairBtn, this.allBtn, clearBtn)));
        this.auxStatus = h('p', { class: 'hint', 'aria-live': 'polite' }, 'Two links for looks, pinned to two components; they do not change the motion.');
        this.auxPick = h('button', { type: 'button', 'aria-pressed': 'false', onclick: () => this.startAux() }, 'Pick two points');
        this.auxAdd = h('button', { type: 'button', class: 'primary', disabled: true, onclick: () => this.commitAux() }, 'Add auxiliary link');
        this.auxCancel = h('button', { type: 'button', class: 'link', hidden: true, onclick: () => this.cancelAux() }, 'Cancel');
        const auxSec = h('section', { class: 'panel', 'aria-labelledby': 'aux-h' }, h('h2', { id: 'aux-h' }, 'Auxiliary link'),
            this.auxStatus, h('div', { class: 'button-row' }, this.auxPick, this.auxAdd, this.auxCancel));
        this.shapeStatus = h('p', { class: 'hint', 'aria-live': 'polite' },
            'Curve every link through its pins, with tangents chosen so that adjacent links flow into each other over the whole motion.');
        this.tensionInput = h('input', { type: 'range', name: 'tension', min: '0', max: '3', step: '0.1', value: '1',
            'aria-label': 'Tension of every link', oninput: () => { this.tensionOut.textContent = Number(this.tensionInput.value).toFixed(1); } });
        this.tensionOut = h('output', { class: 'tension-value' }, '1.0');
        this.shapeBtn = h('button', { type: 'button', class: 'primary', onclick: () => this.shapeLinks() }, 'Shape links');
        const shapeSec = h('section', { class: 'panel', 'aria-labelledby': 'shape-h' }, h('h2', { id: 'shape-h' }, 'Shape links'),
            this.shapeStatus, h('label', { class: 'range-row' }, 'Tension ', this.tensionInput, this.tensionOut),
            h('div', { class: 'button-row' }, this.shapeBtn));
        const histEl = h('div');
        const histSec = h('section', { class: 'panel', 'aria-labelledby': 'history-h' }, h('h2', { id: 'history-h' }, 'History'), histEl);
        const optEl = h('div');
        const optSec = h('section', { class: 'panel', 'aria-labelledby': 'opt-h' }, h('h2', { id: 'opt-h' }, 'Optimize'), optEl);
        this.exportBtn = h('button', { type: 'button', onclick: () => this.exportJson() }, 'Export JSON');
        this.stepInfo = h('p', { class: 'muted' });
        const expSec = h('section', { class: 'panel', 'aria-labelledby': 'export-h' }, h('h2', { id: 'export-h' }, 'Current step'), this.stepInfo,
            h('div', { class: 'button-row' }, this.exportBtn,
                ...['svg', 'dxf', 'stl'].map((f) => h('button', {
                    type: 'button',
                    title: f === 'stl' ? 'Parts extruded for 3D printing' : 'Parts laid out for laser cutting',
                    onclick: () => this.exportParts(f),
                }, f.toUpperCase()))));

        clear(this.root, h('div', { class: 'editor' },
            h('div', { class: 'editor-main' },
                h('div', { class: 'toolbar' }, h('div', { class: 'title-block' }, this.crumbs, h('div', { class: 'title-line' }, this.title, this.versionEl)),
                    legend, this.layerLegend, h('div', { class: 'button-row view-buttons', role: 'group', 'aria-label': 'View' }, this.layerBtn, zout, zin, fitBtn)),
                this.banner,
                h('div', { class: 'canvas-wrap' }, this.canvas, this.canvasTip),
                timelineEl, plotEl, gallery),
            h('aside', { class: 'editor-side', 'aria-label': 'Design tools' }, motorsSec, histSec, auxSec, shapeSec, optSec, expSec)));

        if (typeof ResizeObserver !== 'undefined') {
            this.resizeObs = new ResizeObserver(() => { this.dirty = true; });
            this.resizeObs.observe(this.canvas);
            this.resizeObs.observe(plotEl);
        }
        this.canvasCtl = new CanvasController(this.canvas, {
            onClick: (w) => this.canvasClick(w),
            onHover: (w) => this.canvasHover(w),
            onViewChange: () => { this.dirty = true; },
            onResize: () => { this.dirty = true; },
        });
        this.timeline = new Timeline(timelineEl, plotEl, {
            onToggle: () => this.togglePlay(),
            onStep: (d) => this.stepTime(d),
            onScrub: (t) => this.setTime(t),
            onSpeed: (s) => { this.speed = s; },
        });
        this.gallery = new Gallery(this.galleryEl, {
            onHover: (i) => this.hoverCand(i),
            onCommit: (i) => this.commit(i),
        });
        this.historyView = new HistoryView(histEl, {
            onUndo: () => this.undo(),
            onRedo: () => this.redo(),
            onSelect: (id) => this.checkout(id, 'jump'),
        });
        this.optimize = new OptimizePanel(optEl, {
            getDesign: () => this.design,
            onJobFinished: () => this.refresh(),
            onOpenResult: async (step) => {
                await this.refresh();
                this.checkout(step, 'result');
            },
        });
    }

    /* ------------------------------------------------------------------ loading */

    async load() {
        try {
            const [d, s] = await Promise.all([api.design(this.id), api.steps(this.id)]);
            await this.applyDesign(d.design, s);
            this.fit();
            this.optimize.resume(this.id);
            api.project(d.design.project).then(async (p) => {
                const team = await api.team(p.project.team).catch(() => null);
                clear(this.crumbs, h('a', { href: '#/teams' }, 'Teams'), ' / ',
                    h('a', { href: `#/teams/${p.project.team}` }, team ? team.team.name : 'Team'), ' / ',
                    h('a', { href: `#/projects/${p.project.id}` }, p.project.name));
            }).catch(() => {});
        } catch (e) {
            this.showBanner(describeError(e, 'design'), null);
        }
    }

    /*
     * Take `design` (the service's design with its assembly) and optionally its steps
     * document; fetch the motion of the new current step.
     */
    async applyDesign(design, stepsDoc) {
        const stepChanged = !this.design || this.design.step !== design.step;
        this.design = design;
        try {
            this.model = parseAssembly(design.assembly);
        } catch (e) {
            this.showBanner(`The current step's file cannot be read: ${e.message}`, null);
            return;
        }
        this.title.textContent = design.name;
        this.versionEl.textContent = `version ${design.version}`;
        const steps = stepsDoc || await api.steps(this.id);
        this.history.update(steps);
        if (stepChanged) {
            this.motion = null;
            this.items = [];
            this.hoverCandidate = null;
            try {
                const m = await api.motion(this.id);
                this.motion = unwrapMotion(m);
                if (!this.motion) throw new Error('the service sent no motion');
            } catch (e) {
                this.motion = null;
                showError(e, 'motion');
            }
        }
        this.targets = targetPaths(this.model, this.motion);
        this.updateLayers();
        if (stepChanged && this.canvasCtl.fitted && !this.inView(motionBounds(this.model, this.motion))) this.fit();
        this.timeline.setSamples(this.motion ? this.motion.samples : this.model.samples);
        const sig = this.motion && this.motion.sigma_min;
        this.timeline.setSigma(sig || [], sig ? lowPoints(sig, 3, 0.8) : []);
        this.renderSide();
        this.dirty = true;
    }

    /* ------------------------------------------------------------------ side panel */

    renderSide() {
        const remaining = (this.design && this.design.motors_remaining) || [];
        const sel = this.selection;
        if (sel.motor && !remaining.includes(sel.motor)) this.selection = { motor: null, a: null, b: null };
        clear(this.motorList, remaining.map((id) => h('button', { type: 'button', class: 'motor-btn',
            'aria-pressed': this.selection.motor === id ? 'true' : 'false', 'data-motor': id,
            onclick: () => this.selectMotor(id) }, h('span', { class: 'swatch dot', style: { background: colors.motor }, 'aria-hidden': 'true' }), id)));
        const comps = this.model ? this.model.components.map((c) => c.id) : [];
        for (const [sel2, val] of [[this.pickA, this.selection.a], [this.pickB, this.selection.b]]) {
            clear(sel2, h('option', { value: '' }, 'any'), comps.map((c) => h('option', { value: c, selected: c === val }, c)));
        }
        this.shapeBtn.disabled = this.busy || !this.model;
        const hasMotor = !!this.selection.motor;
        this.pickA.disabled = this.pickB.disabled = this.pairBtn.disabled = this.allBtn.disabled = !hasMotor;
        this.updateStatus();
        this.historyView.render(this.history, this.busy);
        const s = this.design;
        if (s && this.model) {
            const mot = this.motion;
            const sm = mot && minimum(mot.sigma_min);
            const node = this.history.currentNode();
            const err = node && (node.summary.step_marker_rms ?? node.summary.marker_rms_after ?? node.summary.marker_rms);
            this.stepInfo.textContent = `${this.model.components.length} components, ${this.model.pins.length} pins, ` +
                `${remaining.length} joint motor${remaining.length === 1 ? '' : 's'} left` +
                (Number.isFinite(err) ? `; marker error ${percent(err)}` : '') +
                (sm ? `; σmin ${sigma(sm.value)} at its lowest` : '') +
                (mot && mot.valid === false ? '; does not move through the whole cycle' : '') + '.';
        }
    }

    updateStatus() {
        const sel = this.selection;
        const remaining = (this.design && this.design.motors_remaining) || [];
        let text;
        if (!this.design) text = 'Loading the design…';
        else if (!remaining.length) text = 'Every joint motor has been replaced: the mechanism runs from its crank alone. Optimize it, or export it.';
        else if (!sel.motor) text = `${remaining.length} motor${remaining.length === 1 ? '' : 's'} to replace. Click a red motor on the canvas, or choose one here.`;
        else if (sel.a && !sel.b) text = `Motor ${sel.motor}: the link starts on ${sel.a}. Click the second component it should join.`;
        else if (sel.a && sel.b) text = `Motor ${sel.motor}: links between ${sel.a} and ${sel.b}. Hover a candidate to preview it, click to commit.`;
        else text = `Motor ${sel.motor}: links over all pairs of components. Hover a candidate to preview it, click to commit; or click two components to choose the pair.`;
        this.motorStatus.textContent = text;
    }

    showBanner(text, actions) {
        clear(this.banner, h('span', {}, text), actions || null);
        this.banner.hidden = false;
    }

    hideBanner() {
        this.banner.hidden = true;
        clear(this.banner);
    }

    /* ------------------------------------------------------------------ selection */

    selectMotor(id, viaClick = false) {
        const m = this.model && this.model.motorById.get(id);
        if (!m) return;
        if (this.aux) this.cancelAux();
        if (m.kind !== 'joint') {
            toast(`“${id}” is the phase driver: it turns the finished mechanism and stays.`);
            return;
        }
        const remaining = this.design.motors_remaining || [];
        if (!remaining.includes(id)) return;
        this.selection = { motor: id, a: null, b: null };
        this.renderSide();
        this.search(viaClick ? performance.now() : null);
    }

    clickComponent(id) {
        const sel = this.selection;
        if (!sel.motor) {
            toast('Pick a motor first (a red dot): the link you choose will take over from it.');
            return;
        }
        if (sel.a === id) sel.a = sel.b, sel.b = null;
        else if (sel.b === id) sel.b = null;
        else if (!sel.a) sel.a = id;
        else if (!sel.b) sel.b = id;
        else {
            sel.a = sel.b;
            sel.b = id;
        }
        this.renderSide();
        this.dirty = true;
        if (sel.a && sel.b) this.search(performance.now());
    }

    pickPair() {
        const a = this.pickA.value, b = this.pickB.value;
        if (!a || !b) {
            toast('Choose both components of the pair, or search all pairs.');
            return;
        }
        if (a === b) {
            toast('Choose two different components.');
            return;
        }
        this.selection.a = a;
        this.selection.b = b;
        this.renderSide();
        this.search(performance.now());
    }

    clearSelection() {
        this.selection = { motor: null, a: null, b: null };
        this.items = [];
        this.hoverCandidate = null;
        this.searchSeq++;
        this.gallery.idle('Click a red motor on the canvas (or in the motor list) to see links that can replace it.');
        this.renderSide();
        this.dirty = true;
    }

    canvasClick(w) {
        if (!this.geometry) return;
        const tol = toWorldLength(this.canvasCtl.view, HIT_PX);
        if (this.aux) {
            const h2 = hitTest(this.geometry, w, tol, ['component']);
            if (h2) this.pickAux(h2.id, w);
            return;
        }
        const hit = hitTest(this.geometry, w, tol, ['motor', 'component']);
        if (!hit) return;
        if (hit.kind === 'motor') this.selectMotor(hit.id, true);
        else this.clickComponent(hit.id);
    }

    canvasHover(w) {
        let motor = null, component = null;
        if (w && this.geometry) {
            const tol = toWorldLength(this.canvasCtl.view, HIT_PX);
            const hit = hitTest(this.geometry, w, tol, ['motor', 'component']);
            if (hit && hit.kind === 'motor') motor = hit.id;
            else if (hit && (this.selection.motor || this.aux)) component = hit.id;
            this.canvasTip.textContent = hit ? (hit.kind === 'motor'
                ? (this.model.motorById.get(hit.id).kind === 'joint' ? `motor ${hit.id}: click to replace` : `${hit.id}: the phase driver`)
                : `${hit.id}${this.selection.motor ? ': click to use for the link' : ''}`) : '';
        } else this.canvasTip.textContent = '';
        this.canvas.classList.toggle('pointing', !!(motor || component));
        if (motor !== this.hover.motor || component !== this.hover.component) {
            this.hover = { motor, component };
            this.dirty = true;
        }
    }

    /* ------------------------------------------------------------------ candidates */

    async search(clickTime = null) {
        const sel = this.selection;
        if (!sel.motor || !this.design) return;
        const seq = ++this.searchSeq;
        if (this.searchAbort) this.searchAbort.abort();
        const ctl = typeof AbortController !== 'undefined' ? new AbortController() : null;
        this.searchAbort = ctl;
        this.items = [];
        this.hoverCandidate = null;
        this.dirty = true;
        const pair = sel.a && sel.b ? { a: sel.a, b: sel.b } : {};
        this.gallery.loading(pair.a ? `Searching links between ${pair.a} and ${pair.b} for motor ${sel.motor}…`
            : `Searching links that can replace motor ${sel.motor}…`);
        const t0 = clickTime ?? performance.now();
        try {
            const r = await api.candidates(this.id, { motor: sel.motor, ...pair, count: CANDIDATES }, ctl && ctl.signal);
            if (seq !== this.searchSeq || this.destroyed) return;
            const tResp = performance.now();
            const list = r.candidates || [];
            if (r.step !== undefined && String(r.step) !== String(this.design.step)) {
                this.gallery.error('The design moved on while searching. Search again.');
                return;
            }
            if (!list.length) {
                this.gallery.error(`No link was found for motor ${sel.motor}${pair.a ? ` between ${pair.a} and ${pair.b}` : ''}. Try another pair or motor.`);
                return;
            }
            this.items = list.map((cand, i) => ({ cand, index: Number.isInteger(cand.index) ? cand.index : i, view: null, failed: false }));
            const valid = list.filter((c) => c.valid !== false).length;
            this.gallery.show(this.items, `${valid} of ${list.length} candidates move through the whole cycle` +
                `${Number.isFinite(r.elapsed_ms) ? ` (searched in ${Math.round(r.elapsed_ms)} ms)` : ''}. Hover to preview, click to commit.`);
            this.galleryDirty = true;
            this.pendingTiming = { t0, tResp, motor: sel.motor, pair: !!pair.a, clicked: clickTime !== null };
        } catch (e) {
            if (e && e.name === 'AbortError') return;
            if (seq !== this.searchSeq) return;
            this.gallery.error(describeError(e, pair.a ? 'pair' : 'search'));
        }
    }

    /* Compute one missing candidate preview (the service sent no motion for it). */
    previewStep() {
        const it = this.items.find((x) => !x.view && !x.failed && x.cand.valid !== false);
        if (!it || !this.design) return false;
        try {
            it.view = candidateView(this.design.assembly, it.cand);
        } catch (e) {
            it.failed = true;
            console.warn('linkage-studio: no preview for candidate', it.cand.a, it.cand.b, e.message);
        }
        this.galleryDirty = true;
        if (this.hoverCandidate !== null) this.dirty = true;
        return true;
    }

    hoverCand(i) {
        this.hoverCandidate = i;
        this.gallery.setActive(i);
        this.dirty = true;
    }

    async commit(i) {
        const it = this.items[i];
        if (!it || this.busy || !this.design) return;
        if (it.cand.valid === false) return;
        this.busy = true;
        this.renderSide();
        try {
            const r = await api.commitCandidate(this.id, this.design.version, it.index);
            const motor = it.cand.motor;
            this.selection = { motor: null, a: null, b: null };
            this.items = [];
            this.hoverCandidate = null;
            await this.applyDesign(r.design);
            const left = r.design.motors_remaining.length;
            this.gallery.idle(left ? `Motor ${motor} is now a link. ${left} motor${left === 1 ? '' : 's'} left: click the next one.`
                : 'Every joint motor is replaced: the mechanism runs from its crank alone. Optimize it, or export it.');
            toast(`Committed: ${it.cand.a} ↔ ${it.cand.b} replaces ${motor}.`);
            this.hideBanner();
        } catch (e) {
            this.failed(e, 'commit');
        } finally {
            this.busy = false;
            this.renderSide();
        }
    }

    /* ------------------------------------------------------------------ auxiliary links */

    startAux() {
        this.clearSelection();
        this.aux = { a: null, qa: null, b: null, qb: null, plan: null };
        this.auxPick.setAttribute('aria-pressed', 'true');
        this.auxCancel.hidden = false;
        this.auxAdd.disabled = true;
        this.auxStatus.textContent = 'Click a point on the first component.';
        this.canvas.focus();
        this.dirty = true;
    }

    cancelAux() {
        this.aux = null;
        this.auxPick.setAttribute('aria-pressed', 'false');
        this.auxCancel.hidden = true;
        this.auxAdd.disabled = true;
        this.auxStatus.textContent = 'Two links for looks, pinned to two components; they do not change the motion.';
        this.dirty = true;
    }

    /* A click at world point `w` on component `id` while placing an auxiliary link. */
    pickAux(id, w) {
        const aux = this.aux;
        const pose = poseAt(this.model, this.motion, this.t);
        const q = untransform(pose.get(id), w);
        if (!aux.a || (aux.a && aux.b)) {
            Object.assign(aux, { a: id, qa: q, b: null, qb: null, plan: null });
            this.auxStatus.textContent = `First point on ${id}. Click a point on the second component.`;
            this.auxAdd.disabled = true;
        } else if (id === aux.a) {
            toast('Pick the second point on another component.');
            return;
        } else {
            Object.assign(aux, { b: id, qb: q });
            aux.plan = planDyad(this.model, aux.a, aux.qa, aux.b, aux.qb);
            this.auxStatus.textContent = `A dyad from ${aux.a} to ${aux.b} (links ${Math.round(aux.plan.la)} and ${Math.round(aux.plan.lb)} ${this.model.units}). Add it, or click again to start over.`;
            this.auxAdd.disabled = false;
        }
        this.dirty = true;
    }

    dyadAt(pose) {
        const aux = this.aux;
        if (!aux || !aux.a) return null;
        const pa = transform(pose.get(aux.a), aux.qa);
        if (!aux.b) return { pa, joint: null, pb: null };
        const pb = transform(pose.get(aux.b), aux.qb);
        return { pa, pb, joint: dyadJoint(pa, pb, aux.plan.la, aux.plan.lb, aux.plan.side) };
    }

    async commitAux() {
        const aux = this.aux;
        if (!aux || !aux.plan || this.busy) return;
        this.busy = true;
        this.renderSide();
        try {
            const r = await api.commitAuxiliary(this.id, this.design.version, { a: aux.a, qa: aux.qa,
                b: aux.b, qb: aux.qb, joint: aux.plan.joint });
            this.cancelAux();
            await this.applyDesign(r.design);
            toast(`Auxiliary link added between ${aux.a} and ${aux.b}.`);
            this.hideBanner();
        } catch (e) {
            this.failed(e, 'auxiliary');
        } finally {
            this.busy = false;
            this.renderSide();
        }
    }

    /* ------------------------------------------------------------------ shapes and layers */

    /* The layer toggle and legend for the current model's "layer" fields. */
    updateLayers() {
        const layers = this.model ? modelLayers(this.model) : [];
        this.layerBtn.hidden = layers.length === 0;
        if (!layers.length) this.showLayers = false;
        this.layerBtn.setAttribute('aria-pressed', this.showLayers ? 'true' : 'false');
        const unlayered = this.model ? this.model.components.filter((c) => c.layer === null).length : 0;
        clear(this.layerLegend, ...layers.map((l) => h('li', { 'data-layer': String(l) },
            h('span', { class: 'swatch line', style: { background: layerStyle(l).stroke } }),
            l === 0 ? 'layer 0 (back)' : `layer ${l}`)),
        unlayered && layers.length ? h('li', {}, h('span', { class: 'swatch line', style: { background: layerStyle(null).stroke } }), 'no layer') : null);
        this.layerLegend.hidden = !this.showLayers;
        this.roleLegend.hidden = this.showLayers; /* the layer legend takes its place */
        const n = this.model ? shapedCount(this.model) : 0;
        const s = this.model && this.model.doc.shaping;
        this.shapeStatus.textContent = n
            ? `${n} link${n === 1 ? ' is' : 's are'} shaped${s && Number.isFinite(s.tension) ? ` (tension ${s.tension})` : ''}` +
              (s && s.after && s.before ? `: tangent change ${s.before.mean.toFixed(2)} → ${s.after.mean.toFixed(2)} rad on average.` : '.') +
              ' Shape again with another tension, or undo to straight bars.'
            : 'Curve every link through its pins, with tangents chosen so that adjacent links flow into each other over the whole motion.';
    }

    toggleLayers() {
        if (this.layerBtn.hidden) return;
        this.showLayers = !this.showLayers;
        this.updateLayers();
        this.dirty = true;
    }

    async shapeLinks() {
        if (this.busy || !this.design) return;
        const tension = Number(this.tensionInput.value);
        this.busy = true;
        this.renderSide();
        try {
            const r = await api.shapeLinks(this.id, this.design.version, tension);
            await this.applyDesign(r.design);
            const s = r.design.step_summary || {};
            toast(s.after ? `Links shaped (tension ${tension.toFixed(1)}): tangent change ${s.before.mean.toFixed(2)} → ${s.after.mean.toFixed(2)} rad on average.`
                : 'Links shaped.');
            this.hideBanner();
        } catch (e) {
            if (e && (e.code === 'no_route' || e.status === 405)) toast(describeError(e, 'shape'));
            else this.failed(e, 'shape');
        } finally {
            this.busy = false;
            this.renderSide();
        }
    }

    /* ------------------------------------------------------------------ history */

    undo() {
        const target = this.history.undoTarget();
        if (!target) return toast('Nothing to undo: this is the input character.');
        return this.checkout(target, 'undo');
    }

    redo() {
        const target = this.history.redoTarget();
        if (!target) return toast('Nothing to redo from this step.');
        return this.checkout(target, 'redo');
    }

    async checkout(step, why) {
        if (this.busy || !this.design) return;
        this.busy = true;
        this.renderSide();
        try {
            const r = await api.checkout(this.id, this.design.version, step);
            this.items = [];
            this.hoverCandidate = null;
            const keepMotor = this.selection.motor;
            await this.applyDesign(r.design);
            this.hideBanner();
            if (why === 'undo') toast('Undone.');
            else if (why === 'redo') toast('Redone.');
            else if (why === 'result') toast('The optimization result is now the current step.');
            if (keepMotor && (r.design.motors_remaining || []).includes(keepMotor)) this.search();
            else {
                this.selection = { motor: null, a: null, b: null };
                this.gallery.idle('Click a red motor on the canvas (or in the motor list) to see links that can replace it.');
            }
        } catch (e) {
            this.failed(e, 'checkout');
        } finally {
            this.busy = false;
            this.renderSide();
        }
    }

    /*
     * Pick up changes made outside this page that do not move the current step (a job
     * adding its result to the tree bumps the version): the tree and version update,
     * the canvas and selection stay. A moved current step is applied in full.
     */
    async refresh() {
        try {
            const [d, s] = await Promise.all([api.design(this.id), api.steps(this.id)]);
            if (this.design && d.design.step === this.design.step) {
                this.design = d.design;
                this.versionEl.textContent = `version ${d.design.version}`;
                this.history.update(s);
                this.renderSide();
            } else {
                await this.applyDesign(d.design, s);
            }
            this.optimize.rerender();
        } catch (e) {
            showError(e, 'design');
        }
    }

    /* An API failure of a change: a conflict gets the banner, anything else a message. */
    failed(e, context) {
        if (e && e.status === 409 && e.code === 'stale_version') {
            const cur = e.body && e.body.design;
            this.conflict = cur || null;
            const reload = h('button', { type: 'button', class: 'primary', onclick: () => this.reloadAfterConflict() }, 'Reload the design');
            this.showBanner(`Someone on your team changed this design first${cur ? ` (it is now at version ${cur.version}, step ${cur.step})` : ''}. ` +
                'Nothing you chose or typed is lost: reload to see their change, then carry on.', reload);
            reload.focus();
            return;
        }
        if (e && e.code === 'no_search' && this.selection.motor) {
            toast(describeError(e, context));
            this.search();
            return;
        }
        showError(e, context);
    }

    async reloadAfterConflict() {
        const keep = { ...this.selection };
        try {
            const [d, s] = await Promise.all([api.design(this.id), api.steps(this.id)]);
            await this.applyDesign(d.design, s);
            this.hideBanner();
            this.conflict = null;
            const remaining = d.design.motors_remaining || [];
            if (keep.motor && remaining.includes(keep.motor)) {
                const comps = this.model.compById;
                this.selection = { motor: keep.motor, a: comps.has(keep.a) ? keep.a : null, b: comps.has(keep.b) ? keep.b : null };
                this.renderSide();
                this.search();
                toast(`Reloaded. Motor ${keep.motor} is still selected; its candidates are searched again on the new step.`);
            } else {
                this.selection = { motor: null, a: null, b: null };
                this.renderSide();
                this.gallery.idle(keep.motor ? `Reloaded. Motor ${keep.motor} was replaced in the meantime; pick another one.`
                    : 'Reloaded. Click a red motor to carry on.');
            }
        } catch (e) {
            showError(e, 'design');
        }
    }

    /* ------------------------------------------------------------------ export */

    async exportJson() {
        try {
            const f = await api.exportDesign(this.id, 'json');
            const blob = new Blob([f.text], { type: 'application/json' });
            const url = URL.createObjectURL(blob);
            const a = h('a', { href: url, download: f.filename, hidden: true });
            document.body.appendChild(a);
            a.click();
            a.remove();
            setTimeout(() => URL.revokeObjectURL(url), 10000);
            toast(`Exported ${f.filename}.`);
        } catch (e) {
            showError(e, 'export');
        }
    }

    async exportParts(format) {
        try {
            const f = await api.exportParts(this.id, format);
            const url = URL.createObjectURL(f.blob);
            const a = h('a', { href: url, download: f.filename, hidden: true });
            document.body.appendChild(a);
            a.click();
            a.remove();
            setTimeout(() => URL.revokeObjectURL(url), 10000);
            toast(`Exported ${f.filename}.`);
        } catch (e) {
            showError(e, 'export');
        }
    }

    /* ------------------------------------------------------------------ time */

    togglePlay() {
        this.playing = !this.playing;
        this.resetStats();
        this.dirty = true;
    }

    resetStats() {
        this.stats = { frames: 0, drawMs: 0, since: performance.now(), maxGap: 0, last: 0 };
    }

    samples() {
        return this.motion ? this.motion.samples : (this.model ? this.model.samples : 1);
    }

    setTime(t) {
        this.t = wrapTime(t, this.samples());
        this.dirty = true;
        this.galleryDirty = true;
    }

    stepTime(d) {
        this.playing = false;
        this.setTime(Math.round(this.t) + d);
    }

    fit() {
        if (!this.model) return;
        this.canvasCtl.fitTo(motionBounds(this.model, this.motion));
    }

    /* Whether world bounds `b` are inside what the canvas shows. */
    inView(b) {
        if (!b) return true;
        const v = visibleBounds(this.canvasCtl.view);
        return b.minX >= v.minX && b.maxX <= v.maxX && b.minY >= v.minY && b.maxY <= v.maxY;
    }

    key(e) {
        if (typingInto(e.target) || e.altKey) return;
        const mod = e.ctrlKey || e.metaKey;
        const k = e.key;
        if (k === ' ' || k === 'Spacebar') {
            const tag = e.target && e.target.tagName;
            if (tag === 'BUTTON' || tag === 'A') return; /* Space activates the focused control. */
            e.preventDefault();
            this.togglePlay();
        } else if ((k === 'ArrowLeft' || k === 'ArrowRight') && !mod) {
            e.preventDefault();
            this.stepTime(k === 'ArrowLeft' ? -1 : 1);
        } else if ((k === 'z' || k === 'Z') && (mod || (!e.ctrlKey && !e.metaKey))) {
            e.preventDefault();
            if (e.shiftKey) this.redo();
            else this.undo();
        } else if ((k === 'y' || k === 'Y') && mod) {
            e.preventDefault();
            this.redo();
        } else if (k === 'Escape') {
            if (this.aux) this.cancelAux();
            this.clearSelection();
        } else if ((k === 'f' || k === 'F') && !mod) {
            this.fit();
        } else if ((k === 'l' || k === 'L') && !mod) {
            this.toggleLayers();
        }
    }

    /* ------------------------------------------------------------------ drawing */

    overlay(pose) {
        const i = this.hoverCandidate;
        if (i === null || i === undefined || !this.items[i]) return {};
        const it = this.items[i];
        if (it.view) {
            const cpose = poseAt(it.view.model, it.view.motion, this.t);
            return { overlay: { geometry: sceneGeometry(it.view.model, cpose), link: it.view.link,
                paths: it.view.motion.markers } };
        }
        const c = it.cand;
        const sa = pose.get(c.a), sb = pose.get(c.b);
        return sa && sb ? { hint: { pa: transform(sa, c.qa), pb: transform(sb, c.qb) } } : {};
    }

    drawMain() {
        if (!this.model) {
            this.canvasCtl.draw((ctx, view) => {
                ctx.fillStyle = colors.background;
                ctx.fillRect(0, 0, view.width, view.height);
            });
            return;
        }
        const pose = poseAt(this.model, this.motion, this.t);
        const ov = this.overlay(pose);
        this.geometry = this.canvasCtl.draw((ctx, view) => drawScene(ctx, view, {
            model: this.model, pose, targetPaths: this.targets,
            motionPaths: this.motion ? this.motion.markers : null,
            selection: { motor: this.selection.motor, a: this.selection.a, b: this.selection.b,
                hoverMotor: this.hover.motor, hoverComponent: this.hover.component },
            dyad: this.dyadAt(pose),
            layers: this.showLayers,
            ...ov,
        }));
    }

    frame(now) {
        if (this.destroyed) return;
        this.raf = requestAnimationFrame((t) => this.frame(t));
        const last = this.lastFrame || now;
        const dt = Math.min(0.25, (now - last) / 1000);
        this.lastFrame = now;
        if (this.playing) {
            this.t = wrapTime(this.t + (dt * this.speed * this.samples()) / CYCLE_SECONDS, this.samples());
            if (this.stats.last) this.stats.maxGap = Math.max(this.stats.maxGap, now - this.stats.last);
            this.stats.last = now;
            this.stats.frames++;
        }
        const t0 = performance.now();
        if ((window.devicePixelRatio || 1) !== this.canvasCtl.view.dpr) this.dirty = true;
        const needMain = this.playing || this.dirty || this.canvasCtl.dirty;
        if (needMain) {
            this.drawMain();
            this.timeline.update(this.t, this.playing);
            this.timeline.drawPlot(this.t);
            this.dirty = false;
        }
        if (this.playing || this.galleryDirty) {
            const base = { model: this.model, motion: this.motion, targetPaths: this.targets };
            if (this.model && this.gallery.draw(this.t, base)) {
                this.galleryDirty = false;
                if (this.pendingTiming) {
                    const p = this.pendingTiming;
                    this.pendingTiming = null;
                    const rec = { motor: p.motor, pair: p.pair, clicked: p.clicked,
                        toResponse: p.tResp - p.t0, toDrawn: performance.now() - p.t0 };
                    instruments().timings.push(rec);
                    this.gallery.el.dataset.drawn = String(instruments().timings.length);
                }
            }
        }
        if (this.playing) this.stats.drawMs += performance.now() - t0;
        /* Candidate previews computed here cost a frame each; spend at most one per frame. */
        if (this.items.length && this.previewStep()) this.galleryDirty = true;
    }

    /* For tests and tools: the client-coordinate point of a motor, component or marker. */
    screenPoint(kind, id) {
        if (!this.geometry) return null;
        const list = { motor: this.geometry.motors, marker: this.geometry.markers, component: this.geometry.components }[kind];
        const it = list && list.find((x) => x.id === id);
        if (!it) return null;
        let w = it.at;
        if (kind === 'component') {
            const p = it.points;
            w = p.length >= 2 && it.kind !== 'outline' ? [(p[0][0] + p[1][0]) / 2, (p[0][1] + p[1][1]) / 2] : p[0];
            if (it.kind === 'curve') w = p[Math.floor(p.length / 2)]; /* on the curve, away from pins */
            if (it.kind === 'outline') {
                /* The centroid of the outline's vertices. */
                w = [p.reduce((a, q) => a + q[0], 0) / p.length, p.reduce((a, q) => a + q[1], 0) / p.length];
            }
        }
        const s = toScreen(this.canvasCtl.view, w);
        const r = this.canvas.getBoundingClientRect();
        return [r.left + s[0], r.top + s[1]];
    }

    frameStats() {
        const s = this.stats;
        const secs = (performance.now() - s.since) / 1000;
        return { frames: s.frames, seconds: secs, fps: s.frames / secs, maxGapMs: s.maxGap,
            drawMsPerFrame: s.frames ? s.drawMs / s.frames : 0 };
    }
}
