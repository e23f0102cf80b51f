/*
 * A canvas with a view (geom/view.js) the designer moves: drag to pan, wheel or pinch to
 * zoom about the pointer, keys + and - to zoom, sharp at any device pixel ratio. Clicks
 * (a press and release that did not move) and hovers are reported in world coordinates;
 * drawing goes through draw(fn), which sizes the backing store and hands fn the context
 * in CSS pixels.
 */
import { createView, resize, pan, zoomAt, pinch, fit, toWorld, wheelFactor, backingSize,
    pixelTransform } from '../geom/view.js';

const DRAG_PX = 4;

export class CanvasController {
    constructor(canvas, handlers = {}) {
        this.canvas = canvas;
        this.ctx = canvas.getContext('2d');
        this.handlers = handlers;
        this.view = createView(canvas.clientWidth || 300, canvas.clientHeight || 150,
            window.devicePixelRatio || 1);
        this.pointers = new Map();
        this.dragged = false;
        this.fitted = false;
        this.dirty = true;
        this.listeners = [];
        const on = (el, ev, fn, opts) => {
            el.addEventListener(ev, fn, opts);
            this.listeners.push([el, ev, fn, opts]);
        };
        on(canvas, 'pointerdown', (e) => this.down(e));
        on(canvas, 'pointermove', (e) => this.move(e));
        on(canvas, 'pointerup', (e) => this.up(e));
        on(canvas, 'pointercancel', (e) => this.cancel(e));
        on(canvas, 'pointerleave', (e) => {
            if (!this.pointers.size && this.handlers.onHover) this.handlers.onHover(null, null);
        });
        on(canvas, 'wheel', (e) => this.wheel(e), { passive: false });
        on(canvas, 'keydown', (e) => this.key(e));
    }

    destroy() {
        for (const [el, ev, fn, opts] of this.listeners) el.removeEventListener(ev, fn, opts);
        this.listeners = [];
    }

    local(e) {
        const r = this.canvas.getBoundingClientRect();
        return [e.clientX - r.left, e.clientY - r.top];
    }

    setView(v) {
        this.view = v;
        this.dirty = true;
        if (this.handlers.onViewChange) this.handlers.onViewChange(v);
    }

    /* Fit world bounds `b` into the canvas. */
    fitTo(b, margin = 28) {
        this.ensureSize();
        this.setView(fit(this.view, b, margin));
        this.fitted = true;
    }

    zoomBy(f, at) {
        this.setView(zoomAt(this.view, f, at || [this.view.width / 2, this.view.height / 2]));
    }

    /* Match the view to the element's size and the device pixel ratio. */
    ensureSize() {
        const w = this.canvas.clientWidth, hgt = this.canvas.clientHeight;
        const dpr = window.devicePixelRatio || 1;
        const v = this.view;
        if (w > 0 && hgt > 0 && (w !== v.width || hgt !== v.height || dpr !== v.dpr)) {
            this.view = resize(v, w, hgt, dpr);
            this.dirty = true;
            if (this.handlers.onResize) this.handlers.onResize(this.view);
        }
        const b = backingSize(this.view);
        if (this.canvas.width !== b.width || this.canvas.height !== b.height) {
            this.canvas.width = b.width;
            this.canvas.height = b.height;
            this.dirty = true;
        }
        return this.view;
    }

    /* Draw with fn(ctx, view) in CSS pixels. */
    draw(fn) {
        this.ensureSize();
        const ctx = this.ctx;
        ctx.setTransform(...pixelTransform(this.view));
        ctx.clearRect(0, 0, this.view.width, this.view.height);
        const r = fn(ctx, this.view);
        this.dirty = false;
        return r;
    }

    down(e) {
        this.canvas.setPointerCapture(e.pointerId);
        const p = this.local(e);
        this.pointers.set(e.pointerId, { start: p, last: p });
        this.dragged = this.pointers.size > 1;
    }

    move(e) {
        const p = this.local(e);
        const ptr = this.pointers.get(e.pointerId);
        if (!ptr) {
            if (this.handlers.onHover) this.handlers.onHover(toWorld(this.view, p), p);
            return;
        }
        if (this.pointers.size === 2) {
            const [a, b] = [...this.pointers.values()];
            const a0 = a.last, b0 = b.last;
            ptr.last = p;
            this.setView(pinch(this.view, a0, b0, a.last, b.last));
            this.dragged = true;
            return;
        }
        if (!this.dragged && Math.hypot(p[0] - ptr.start[0], p[1] - ptr.start[1]) > DRAG_PX) {
            this.dragged = true;
            this.canvas.classList.add('panning');
        }
        if (this.dragged) this.setView(pan(this.view, p[0] - ptr.last[0], p[1] - ptr.last[1]));
        ptr.last = p;
    }

    up(e) {
        const ptr = this.pointers.get(e.pointerId);
        this.pointers.delete(e.pointerId);
        this.canvas.classList.remove('panning');
        if (ptr && !this.dragged && this.pointers.size === 0 && this.handlers.onClick) {
            const p = this.local(e);
            this.handlers.onClick(toWorld(this.view, p), p, e);
        }
        if (this.pointers.size === 0) this.dragged = false;
    }

    cancel(e) {
        this.pointers.delete(e.pointerId);
        this.canvas.classList.remove('panning');
        if (this.pointers.size === 0) this.dragged = false;
    }

    wheel(e) {
        e.preventDefault();
        /* Trackpad pinches arrive as wheel events with ctrlKey; they are finer. */
        const f = wheelFactor(e.ctrlKey ? e.deltaY * 4 : e.deltaY, e.deltaMode);
        this.zoomBy(f, this.local(e));
    }

    key(e) {
        if (e.key === '+' || e.key === '=') this.zoomBy(1.25);
        else if (e.key === '-' || e.key === '_') this.zoomBy(1 / 1.25);
        else return;
        e.preventDefault();
    }
}
