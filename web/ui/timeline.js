/*
 * The animation controls under the canvas: play and pause, single-sample steps, a scrub
 * slider over the cycle, the playback speed, and the sigma_min plot whose low points are
 * marked and which jumps the animation to the sample clicked.
 */
import { h, clear, icon } from './dom.js';
import { sigma } from './format.js';
import { drawSigmaPlot, plotArea, xToSample } from '../draw/plot.js';
import { backingSize, createView, pixelTransform } from '../geom/view.js';

export const SPEEDS = [0.25, 0.5, 1, 2, 4];

export class Timeline {
    constructor(container, plotContainer, handlers) {
        this.handlers = handlers;
        this.samples = 1;
        this.playBtn = h('button', { type: 'button', class: 'play', 'aria-label': 'Play',
            'aria-keyshortcuts': 'Space', onclick: () => handlers.onToggle() }, icon('play'));
        const back = h('button', { type: 'button', 'aria-label': 'Previous sample',
            'aria-keyshortcuts': 'ArrowLeft', onclick: () => handlers.onStep(-1) }, icon('prev'));
        const fwd = h('button', { type: 'button', 'aria-label': 'Next sample',
            'aria-keyshortcuts': 'ArrowRight', onclick: () => handlers.onStep(1) }, icon('next'));
        this.slider = h('input', { type: 'range', min: 0, max: 99, step: 'any', value: 0,
            class: 'scrub', 'aria-label': 'Time in the motion cycle' });
        this.slider.addEventListener('input', () => handlers.onScrub(Number(this.slider.value)));
        this.slider.addEventListener('keydown', (e) => {
            /* Arrows step whole samples, like the editor's own keys. */
            if (e.key === 'ArrowLeft' || e.key === 'ArrowRight') {
                e.preventDefault();
                e.stopPropagation();
                handlers.onStep(e.key === 'ArrowLeft' ? -1 : 1);
            }
        });
        this.label = h('span', { class: 'time-label', 'aria-live': 'off' }, '0 / 0');
        this.speed = h('select', { 'aria-label': 'Playback speed' },
            SPEEDS.map((s) => h('option', { value: s, selected: s === 1 }, `${s}×`)));
        this.speed.addEventListener('change', () => handlers.onSpeed(Number(this.speed.value)));
        clear(container, this.playBtn, back, fwd, this.slider, this.label, this.speed);

        this.plot = h('canvas', { class: 'sigma-plot', tabindex: 0, role: 'img',
            'aria-label': 'Smallest singular value over the cycle; click to jump there' });
        this.plotTip = h('span', { class: 'plot-tip', 'aria-live': 'polite' });
        clear(plotContainer, this.plot, this.plotTip);
        this.values = [];
        this.lows = [];
        this.plot.addEventListener('click', (e) => {
            const r = this.plot.getBoundingClientRect();
            const area = plotArea(r.width, r.height);
            handlers.onScrub(Math.round(xToSample(area, e.clientX - r.left, this.values.length || this.samples)));
        });
        this.plot.addEventListener('pointermove', (e) => {
            if (!this.values.length) return;
            const r = this.plot.getBoundingClientRect();
            const j = Math.floor(xToSample(plotArea(r.width, r.height), e.clientX - r.left, this.values.length));
            this.plotTip.textContent = `sample ${j}: σmin ${sigma(this.values[j])}`;
        });
        this.plot.addEventListener('pointerleave', () => { this.plotTip.textContent = ''; });
        this.plot.addEventListener('keydown', (e) => {
            /* Enter jumps to the next low point. */
            if (e.key !== 'Enter' || !this.lows.length) return;
            e.preventDefault();
            const next = [...this.lows].sort((a, b) => a.index - b.index)
                .find((l) => l.index > (this.t || 0) + 0.5) || this.lows[0];
            handlers.onScrub(next.index);
        });
    }

    setSamples(n) {
        this.samples = Math.max(1, n);
        this.slider.max = String(Math.max(0, this.samples - 1e-3));
    }

    setSigma(values, lows) {
        this.values = Array.isArray(values) ? values : [];
        this.lows = lows || [];
        const low = this.lows.map((l) => `${sigma(l.value)} at sample ${l.index}`).join(', ');
        this.plot.setAttribute('aria-label', this.values.length
            ? `Smallest singular value over the cycle${low ? `; lowest ${low}` : ''}. Click to jump there, Enter for the next low point.`
            : 'No singular value data for this step');
    }

    update(t, playing) {
        this.t = t;
        if (this.shownPlaying !== playing) {
            clear(this.playBtn, icon(playing ? 'pause' : 'play'));
            this.shownPlaying = playing;
        }
        this.playBtn.setAttribute('aria-label', playing ? 'Pause' : 'Play');
        this.playBtn.setAttribute('aria-pressed', playing ? 'true' : 'false');
        if (document.activeElement !== this.slider || playing) this.slider.value = String(t);
        this.label.textContent = `${Math.floor(t) + 1} / ${this.samples}`;
    }

    drawPlot(t) {
        const w = this.plot.clientWidth, hh = this.plot.clientHeight;
        if (!w || !hh) return;
        const v = createView(w, hh, window.devicePixelRatio || 1);
        const b = backingSize(v);
        if (this.plot.width !== b.width || this.plot.height !== b.height) {
            this.plot.width = b.width;
            this.plot.height = b.height;
        }
        const ctx = this.plot.getContext('2d');
        ctx.setTransform(...pixelTransform(v));
        ctx.clearRect(0, 0, w, hh);
        if (!this.values.length) {
            ctx.fillStyle = '#64748b';
            ctx.font = '12px system-ui, sans-serif';
            ctx.fillText('σmin appears here once the motion is loaded.', 12, hh / 2);
            return;
        }
        drawSigmaPlot(ctx, w, hh, this.values, this.lows, t);
    }
}
