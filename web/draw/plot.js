/*
 * Small line charts drawn on a canvas context in CSS pixels: the sigma_min plot under
 * the timeline (the smallest singular value of the normalised constraint Jacobian over
 * the cycle, FORMAT.md; low values mean the linkage is close to a singular pose) with
 * its low points marked and the current time as a cursor, and the convergence chart of
 * an optimization job. The mapping between samples and x is exported so a click on the
 * plot can jump the animation to the sample under it.
 */
import { colors } from './style.js';

export const plotMargins = { left: 44, right: 10, top: 18, bottom: 8 };

/* The plot area {x0, x1, y0, y1} of a `width` x `height` canvas (y0 at the top). */
export function plotArea(width, height, m = plotMargins) {
    return { x0: m.left, x1: Math.max(m.left + 1, width - m.right), y0: m.top,
        y1: Math.max(m.top + 1, height - m.bottom) };
}

/* The x of fractional sample `t` of `n` (periodic: sample n is the right edge). */
export function sampleToX(area, t, n) {
    return area.x0 + ((area.x1 - area.x0) * t) / Math.max(1, n);
}

/* The fractional sample under `x`, clamped to [0, n). */
export function xToSample(area, x, n) {
    const t = ((x - area.x0) / Math.max(1, area.x1 - area.x0)) * n;
    return Math.min(Math.max(t, 0), n - 1e-9);
}

/* A "nice" upper limit for an axis holding values up to `v` (1, 2 or 5 times 10^k). */
export function niceMax(v) {
    if (!(v > 0)) return 1;
    const e = Math.pow(10, Math.floor(Math.log10(v)));
    for (const f of [1, 2, 5, 10]) if (f * e >= v) return f * e;
    return 10 * e;
}

/* The y of value `v` on a linear axis from `lo` (bottom) to `hi` (top). */
export function valueToY(area, v, lo, hi) {
    const f = hi > lo ? (v - lo) / (hi - lo) : 0;
    return area.y1 - (area.y1 - area.y0) * Math.min(Math.max(f, 0), 1);
}

function fmt(v) {
    if (v === 0) return '0';
    const a = Math.abs(v);
    return a >= 1000 || a < 0.01 ? v.toExponential(1) : +v.toPrecision(2) + '';
}

/*
 * A line chart of `series` ([{values, color, width, fill, dots}]) over `n` samples on the
 * whole `width` x `height` canvas. `opts`: {lo, hi (axis range; hi defaults to a nice
 * maximum of all values), cursor (fractional sample), marks ([{index, value, label}],
 * drawn as red dots), title, log (log10 y axis)}. Returns the plot area.
 */
export function drawLineChart(ctx, width, height, series, n, opts = {}) {
    const area = plotArea(width, height, opts.margins);
    const all = series.flatMap((s) => s.values.filter(Number.isFinite));
    const log = !!opts.log && all.some((v) => v > 0);
    const tr = (v) => (log ? Math.log10(Math.max(v, 1e-300)) : v);
    let lo = opts.lo ?? (log ? Math.floor(Math.min(...all.filter((v) => v > 0).map(tr))) : 0);
    let hi = opts.hi ?? (log ? Math.ceil(Math.max(...all.map(tr))) : niceMax(Math.max(0, ...all)));
    if (!(hi > lo)) hi = lo + 1;
    ctx.save();
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(0, 0, width, height);
    /* Axes and labels. */
    ctx.strokeStyle = colors.grid;
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (const f of [0, 0.5, 1]) {
        const y = Math.round(area.y1 - (area.y1 - area.y0) * f) + 0.5;
        ctx.moveTo(area.x0, y);
        ctx.lineTo(area.x1, y);
    }
    ctx.stroke();
    ctx.fillStyle = colors.muted;
    ctx.font = '11px system-ui, sans-serif';
    ctx.textAlign = 'right';
    ctx.textBaseline = 'middle';
    for (const f of [0, 0.5, 1]) {
        const v = lo + (hi - lo) * f;
        ctx.fillText(log ? `1e${+v.toFixed(1)}` : fmt(v), area.x0 - 5, area.y1 - (area.y1 - area.y0) * f);
    }
    if (opts.title) {
        ctx.textAlign = 'left';
        ctx.textBaseline = 'top';
        ctx.fillText(opts.title, area.x0, 3);
    }
    /* Series. */
    for (const s of series) {
        const pts = [];
        s.values.forEach((v, j) => {
            if (Number.isFinite(v) && (!log || v > 0))
                pts.push([sampleToX(area, j, n), valueToY(area, tr(v), lo, hi)]);
        });
        if (!pts.length) continue;
        if (s.fill) {
            ctx.beginPath();
            ctx.moveTo(pts[0][0], area.y1);
            for (const p of pts) ctx.lineTo(p[0], p[1]);
            ctx.lineTo(pts[pts.length - 1][0], area.y1);
            ctx.closePath();
            ctx.fillStyle = s.fill;
            ctx.fill();
        }
        ctx.beginPath();
        pts.forEach((p, i) => (i ? ctx.lineTo(p[0], p[1]) : ctx.moveTo(p[0], p[1])));
        ctx.strokeStyle = s.color || colors.design;
        ctx.lineWidth = s.width || 1.5;
        ctx.stroke();
        if (s.dots) {
            ctx.fillStyle = s.color || colors.design;
            for (const p of pts) {
                ctx.beginPath();
                ctx.arc(p[0], p[1], 2.5, 0, 2 * Math.PI);
                ctx.fill();
            }
        }
    }
    /* Marks. */
    for (const m of opts.marks || []) {
        const x = sampleToX(area, m.index, n);
        const y = valueToY(area, tr(m.value), lo, hi);
        ctx.beginPath();
        ctx.arc(x, y, 4, 0, 2 * Math.PI);
        ctx.fillStyle = colors.motor;
        ctx.fill();
        ctx.strokeStyle = '#ffffff';
        ctx.lineWidth = 1.5;
        ctx.stroke();
        if (m.label) {
            ctx.fillStyle = colors.motor;
            ctx.textAlign = x > (area.x0 + area.x1) / 2 ? 'right' : 'left';
            ctx.textBaseline = 'bottom';
            ctx.fillText(m.label, x + (ctx.textAlign === 'left' ? 6 : -6), Math.max(area.y0 + 12, y - 3));
        }
    }
    /* Cursor. */
    if (Number.isFinite(opts.cursor)) {
        const x = Math.round(sampleToX(area, opts.cursor, n)) + 0.5;
        ctx.strokeStyle = colors.text;
        ctx.lineWidth = 1;
        ctx.beginPath();
        ctx.moveTo(x, area.y0);
        ctx.lineTo(x, area.y1);
        ctx.stroke();
    }
    ctx.restore();
    return area;
}

/*
 * The sigma_min plot: `values` per sample, `lows` from model/motion.js lowPoints(), the
 * current time `cursor`. Returns the plot area for click mapping.
 */
export function drawSigmaPlot(ctx, width, height, values, lows, cursor) {
    const n = values.length;
    return drawLineChart(ctx, width, height,
        [{ values, color: colors.design, fill: 'rgba(37,99,235,0.12)' }], n, {
            cursor,
            marks: lows.map((l) => ({ index: l.index, value: l.value,
                label: `σ ${fmt(l.value)} at ${l.index}` })),
            title: 'σmin over the cycle',
        });
}
