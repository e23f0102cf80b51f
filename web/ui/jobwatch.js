/*
 * Following one optimization job: its Server-Sent Events stream (api.jobEvents: a
 * "progress" event per new generation and an "end" event when it finishes; the service
 * ends each response and the browser reconnects), with polling of GET /jobs/{id} as the
 * fallback when the stream cannot be opened. Every update calls onUpdate(job); the
 * history of progress per generation is kept for the convergence chart.
 */
import * as api from '../api.js';

export const TERMINAL = new Set(['done', 'failed', 'cancelled']);

/* The job inside an event's data: {"job": {...}}, the job itself, or bare progress. */
export function jobFromEvent(data, previous) {
    if (!data || typeof data !== 'object') return previous;
    if (data.job && typeof data.job === 'object') return data.job;
    if (data.id !== undefined && data.state) return data;
    if (data.generation !== undefined) return { ...(previous || {}), progress: data };
    return previous;
}

export class JobWatch {
    constructor(job, onUpdate) {
        this.job = job;
        this.onUpdate = onUpdate;
        this.series = new Map(); /* generation -> progress */
        this.es = null;
        this.timer = null;
        this.stopped = false;
        this.record(job);
        if (!TERMINAL.has(job.state)) this.open();
    }

    record(job) {
        const p = job && job.progress;
        if (p && Number.isFinite(p.generation)) this.series.set(p.generation, p);
    }

    update(job) {
        if (!job || this.stopped) return;
        this.job = job;
        this.record(job);
        this.onUpdate(job, this);
        if (TERMINAL.has(job.state)) this.stop();
    }

    open() {
        if (typeof EventSource === 'undefined') return this.poll();
        const es = api.jobEvents(this.job.id);
        this.es = es;
        const handle = (ev) => {
            try {
                this.update(jobFromEvent(JSON.parse(ev.data), this.job));
            } catch {
                /* A comment or malformed line: ignore. */
            }
        };
        es.addEventListener('progress', handle);
        es.addEventListener('end', handle);
        es.addEventListener('message', handle);
        es.addEventListener('error', () => {
            /* CLOSED means the browser gave up (an error status): poll instead. */
            if (es.readyState === 2 && !this.stopped) {
                this.es = null;
                this.poll();
            }
        });
    }

    poll() {
        if (this.stopped) return;
        this.timer = setTimeout(async () => {
            try {
                const r = await api.job(this.job.id);
                this.update(r.job);
            } catch {
                /* Keep trying; the panel shows the last state. */
            }
            if (!this.stopped) this.poll();
        }, 1500);
    }

    stop() {
        this.stopped = true;
        if (this.es) this.es.close();
        this.es = null;
        clearTimeout(this.timer);
    }

    /* Progress points ordered by generation. */
    points() {
        return [...this.series.values()].sort((a, b) => a.generation - b.generation);
    }
}
