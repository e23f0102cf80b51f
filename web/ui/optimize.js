/*
 * The optimization panel of the editor (PAPER.md section 5): queue a global optimization
 * of the current step with an evaluation budget, a seed, a priority and optionally
 * tonight's start; then watch it converge live (best objective and marker error per
 * generation) and open its result as a new step. The form keeps what was typed through
 * errors and reloads.
 */
import * as api from '../api.js';
import { h, clear, field } from './dom.js';
import { describeError } from './errors.js';
import { num, percent, sigma, tonight } from './format.js';
import { JobWatch, TERMINAL } from './jobwatch.js';
import { drawLineChart } from '../draw/plot.js';
import { createView, backingSize, pixelTransform } from '../geom/view.js';

export class OptimizePanel {
    constructor(container, handlers) {
        this.handlers = handlers;
        this.watch = null;
        this.evals = h('input', { type: 'number', min: 1, step: 1, value: 2000, name: 'evals' });
        this.seed = h('input', { type: 'number', min: 0, step: 1, value: 1, name: 'seed' });
        this.priority = h('input', { type: 'number', min: -100, max: 100, step: 1, value: 0, name: 'priority' });
        this.tonight = h('input', { type: 'checkbox', name: 'tonight', id: 'opt-tonight' });
        this.queueBtn = h('button', { type: 'submit', class: 'primary' }, 'Queue optimization');
        this.message = h('p', { class: 'form-error', role: 'alert' });
        this.status = h('div', { class: 'job-status', 'aria-live': 'polite' });
        this.chart = h('canvas', { class: 'job-chart', role: 'img', 'aria-label': 'Convergence of the optimization' });
        this.chart.hidden = true;
        this.actions = h('div', { class: 'button-row' });
        const form = h('form', { class: 'opt-form', 'aria-label': 'Queue an optimization' },
            h('div', { class: 'field-row' },
                field('Evaluations', this.evals), field('Seed', this.seed), field('Priority', this.priority)),
            h('div', { class: 'checkbox' }, this.tonight, h('label', { for: 'opt-tonight' }, 'Run tonight (from 22:00)')),
            this.queueBtn, this.message);
        form.addEventListener('submit', (e) => {
            e.preventDefault();
            this.queue();
        });
        clear(container, form, this.status, this.chart, this.actions);
    }

    async queue() {
        const design = this.handlers.getDesign();
        if (!design) return;
        this.message.textContent = '';
        const params = { evals: Math.round(Number(this.evals.value)), seed: Math.round(Number(this.seed.value)) };
        const pr = Math.round(Number(this.priority.value));
        if (pr) params.priority = pr;
        if (this.tonight.checked) params.not_before = tonight();
        if (!(params.evals >= 1)) {
            this.message.textContent = 'Please give a number of evaluations of at least 1.';
            return this.evals.focus();
        }
        this.queueBtn.disabled = true;
        try {
            const r = await api.optimize(design.id, params);
            this.follow(r.job);
        } catch (e) {
            this.message.textContent = describeError(e, 'optimize');
        } finally {
            this.queueBtn.disabled = false;
        }
    }

    /* Look for this design's latest unfinished job and follow it. */
    async resume(designId) {
        try {
            const r = await api.jobs(designId);
            const mine = (r.jobs || []).filter((j) => String(j.design) === String(designId));
            const live = mine.find((j) => !TERMINAL.has(j.state));
            if (live) this.follow(live);
        } catch {
            /* Jobs may not be available on this server; the form still works. */
        }
    }

    follow(job) {
        if (this.watch) this.watch.stop();
        let wasDone = TERMINAL.has(job.state);
        this.watch = new JobWatch(job, (j) => {
            this.render(j);
            /* A finished job added its result to the design's tree: the editor refreshes. */
            if (!wasDone && TERMINAL.has(j.state)) {
                wasDone = true;
                if (this.handlers.onJobFinished) this.handlers.onJobFinished(j);
            }
        });
        this.render(job);
    }

    render(job) {
        const p = job.progress || {};
        const evals = job.evals || 0;
        const done = Number.isFinite(p.evaluations) ? p.evaluations : 0;
        const stateWords = { queued: 'Queued', running: 'Running', paused: 'Paused', done: 'Finished',
            failed: 'Failed', cancelled: 'Cancelled' }[job.state] || job.state;
        const bits = [];
        if (Number.isFinite(p.generation)) bits.push(`generation ${p.generation}`);
        if (evals) bits.push(`${done} of ${evals} evaluations`);
        const line2 = [];
        if (Number.isFinite(p.best)) line2.push(`best objective ${num(p.best)}`);
        if (Number.isFinite(p.marker_rms)) line2.push(`marker error ${percent(p.marker_rms)}`);
        if (Number.isFinite(p.sigma_min_min)) line2.push(`σmin ${sigma(p.sigma_min_min)}`);
        const bar = h('progress', { max: evals || 1, value: job.state === 'done' ? evals || 1 : done,
            'aria-label': 'Optimization progress' });
        clear(this.status,
            h('p', { class: 'job-line', 'data-state': job.state }, h('strong', {}, `Job ${job.id}: ${stateWords}`),
                bits.length ? ` · ${bits.join(' · ')}` : ''),
            bar,
            line2.length ? h('p', { class: 'muted' }, line2.join(' · ')) : null,
            job.error ? h('p', { class: 'form-error' }, `The optimization failed: ${job.error}`) : null,
            job.not_before && job.state === 'queued' ? h('p', { class: 'muted' }, `Starts after ${new Date(job.not_before).toLocaleString()}`) : null);
        clear(this.actions);
        if (!TERMINAL.has(job.state))
            this.actions.appendChild(h('button', { type: 'button', onclick: () => this.cancel(job) }, 'Cancel job'));
        if (job.state === 'done' && job.result_step) {
            const d = this.handlers.getDesign();
            if (d && String(d.step) === String(job.result_step))
                this.actions.appendChild(h('p', { class: 'muted' }, 'The result is the current step.'));
            else
                this.actions.appendChild(h('button', { type: 'button', class: 'primary',
                    onclick: () => this.handlers.onOpenResult(job.result_step) }, 'Open the result'));
        }
        this.drawChart();
    }

    rerender() {
        if (this.watch) this.render(this.watch.job);
    }

    async cancel(job) {
        try {
            const r = await api.cancelJob(job.id);
            if (this.watch) this.watch.update(r.job);
        } catch (e) {
            this.message.textContent = describeError(e, 'job');
        }
    }

    drawChart() {
        const pts = this.watch ? this.watch.points() : [];
        this.chart.hidden = pts.length < 2;
        if (this.chart.hidden) return;
        const w = this.chart.clientWidth || 300, hh = this.chart.clientHeight || 110;
        const v = createView(w, hh, window.devicePixelRatio || 1);
        const b = backingSize(v);
        this.chart.width = b.width;
        this.chart.height = b.height;
        const ctx = this.chart.getContext('2d');
        ctx.setTransform(...pixelTransform(v));
        /* x is the generation; points as dots, since the stream may skip generations. */
        const last = pts[pts.length - 1].generation || 1;
        const best = [], marker = [];
        for (const p of pts) {
            best[p.generation] = p.best;
            marker[p.generation] = p.marker_rms;
        }
        drawLineChart(ctx, w, hh, [
            { values: best, color: '#2563eb', dots: true },
            { values: marker, color: '#16a34a', dots: true },
        ], Math.max(1, last), { log: true, title: 'best objective (blue), marker error (green) per generation' });
    }

    destroy() {
        if (this.watch) this.watch.stop();
    }
}
