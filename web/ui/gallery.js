/*
 * The candidate gallery of motor replacement (PAPER.md section 4.1, Fig. 6): one card
 * per candidate link the service proposed, each a small canvas animating the design as
 * it would move with that link, labelled with its marker error and smallest singular
 * value. Hovering or focusing a card asks the editor to overlay it on the main canvas;
 * clicking it (or Enter) commits it. Cards of candidates that do not move through the
 * whole cycle are shown but cannot be chosen.
 */
import { h, clear } from './dom.js';
import { percent, sigma } from './format.js';
import { createView, fit, backingSize, pixelTransform, toScreen } from '../geom/view.js';
import { drawScene } from '../draw/scene.js';
import { poseAt, motionBounds } from '../model/motion.js';
import { sceneGeometry } from '../model/assembly.js';
import { transform } from '../geom/vec.js';

const CARD_W = 136;
const CARD_H = 96;

export class Gallery {
    constructor(container, handlers) {
        this.el = container;
        this.handlers = handlers;
        this.items = [];
        this.cards = [];
        this.state = 'idle';
        this.drawnOnce = false;
        this.idle('Click a red motor on the canvas (or in the motor list) to see links that can replace it.');
    }

    idle(text) {
        this.state = 'idle';
        this.items = [];
        this.cards = [];
        clear(this.el, h('p', { class: 'gallery-empty' }, text));
    }

    loading(text) {
        this.state = 'loading';
        this.items = [];
        this.cards = [];
        clear(this.el, h('p', { class: 'gallery-empty', 'aria-busy': 'true' }, h('span', { class: 'spinner', 'aria-hidden': 'true' }), text));
    }

    error(text) {
        this.state = 'error';
        this.items = [];
        this.cards = [];
        clear(this.el, h('p', { class: 'gallery-empty gallery-error', role: 'alert' }, text));
    }

    /*
     * Show `items` ([{cand, view}]): `cand` as the service sent it, `view` the
     * candidate's {model, motion, link} once known (see model/candidate.js).
     */
    show(items, caption) {
        this.state = 'ready';
        this.items = items;
        this.drawnOnce = false;
        this.cards = items.map((it, i) => {
            const c = it.cand;
            const valid = c.valid !== false;
            const canvas = h('canvas', { class: 'card-canvas', width: CARD_W, height: CARD_H, 'aria-hidden': 'true' });
            const label = valid
                ? `Candidate ${i + 1}: a link from ${c.a} to ${c.b}, marker error ${percent(c.marker_rms)} of the size, sigma min ${sigma(c.sigma_min_min)}. Choose to commit.`
                : `Candidate ${i + 1}: ${c.a} to ${c.b}, does not move through the cycle`;
            const btn = h('button', { type: 'button', class: `candidate${valid ? '' : ' invalid'}`,
                'data-index': i, 'aria-label': label, disabled: !valid,
                title: valid ? 'Hover to overlay on the design, click to commit' : (c.reason || 'not valid') },
            canvas,
            h('span', { class: 'cand-title' }, `${i + 1} · ${c.a} ↔ ${c.b}`),
            valid ? h('span', { class: 'cand-stats' },
                h('span', { title: 'RMS marker error, as a share of the character size' }, `error ${percent(c.marker_rms)}`),
                h('span', { title: 'Smallest singular value over the cycle: low means close to a singular pose' }, `σmin ${sigma(c.sigma_min_min, 2)}`))
                : h('span', { class: 'cand-stats' }, `won't move: ${c.reason || 'invalid'}`));
            const enter = () => this.handlers.onHover(i);
            const leave = () => this.handlers.onHover(null);
            btn.addEventListener('pointerenter', enter);
            btn.addEventListener('focus', enter);
            btn.addEventListener('pointerleave', leave);
            btn.addEventListener('blur', leave);
            btn.addEventListener('click', () => this.handlers.onCommit(i));
            return { btn, canvas, view: null, fitted: null };
        });
        clear(this.el, h('p', { class: 'gallery-caption' }, caption),
            h('div', { class: 'cards', role: 'group', 'aria-label': 'Candidate links' }, this.cards.map((c) => c.btn)));
    }

    /* Draw every card at fractional sample `t`; `base` is {model, pose} of the current design. */
    draw(t, base) {
        if (this.state !== 'ready') return false;
        const dpr = window.devicePixelRatio || 1;
        this.items.forEach((it, i) => {
            const card = this.cards[i];
            const ctx = card.canvas.getContext('2d');
            let v = card.vw;
            const model = it.view ? it.view.model : base.model;
            const motion = it.view ? it.view.motion : base.motion;
            if (!v || card.fitted !== (it.view ? 'cand' : 'base') || v.dpr !== dpr) {
                v = fit(createView(CARD_W, CARD_H, dpr), motionBounds(model, motion), 8);
                card.vw = v;
                card.fitted = it.view ? 'cand' : 'base';
                const b = backingSize(v);
                card.canvas.width = b.width;
                card.canvas.height = b.height;
                card.canvas.style.width = `${CARD_W}px`;
                card.canvas.style.height = `${CARD_H}px`;
            }
            ctx.setTransform(...pixelTransform(v));
            ctx.clearRect(0, 0, CARD_W, CARD_H);
            if (it.view) {
                const pose = poseAt(model, motion, t);
                const geometry = sceneGeometry(model, pose);
                drawScene(ctx, v, { model, pose, geometry, compact: true,
                    targetPaths: base.targetPaths, motionPaths: motion.markers,
                    selection: {} });
                /* The new link on top, in the candidate colour. */
                const link = geometry.components.find((c) => c.id === it.view.link);
                if (link) drawLinkBar(ctx, v, link.points);
            } else {
                const pose = poseAt(base.model, base.motion, t);
                drawScene(ctx, v, { model: base.model, pose, compact: true,
                    targetPaths: base.targetPaths, motionPaths: base.motion && base.motion.markers,
                    selection: {} });
                const c = it.cand;
                const sa = pose.get(c.a), sb = pose.get(c.b);
                if (sa && sb) drawLinkBar(ctx, v, [transform(sa, c.qa), transform(sb, c.qb)], true);
            }
        });
        this.drawnOnce = true;
        return true;
    }

    setActive(i) {
        this.cards.forEach((c, k) => c.btn.classList.toggle('active', k === i));
    }
}

function drawLinkBar(ctx, view, pts, dashed = false) {
    ctx.save();
    ctx.strokeStyle = '#c026d3';
    ctx.lineWidth = 3.5;
    ctx.lineCap = 'round';
    if (dashed) ctx.setLineDash([5, 4]);
    ctx.beginPath();
    pts.forEach((p, i) => {
        const [x, y] = toScreen(view, p);
        if (i) ctx.lineTo(x, y);
        else ctx.moveTo(x, y);
    });
    ctx.stroke();
    ctx.restore();
}
