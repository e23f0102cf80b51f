/*
 * Markers and their paths: the target trajectory (green, drawn first and wider, so the
 * current motion shows on top of it), the current motion's trajectory in the design
 * colour, and the marker itself at the current time. Paths are closed: the motion is a
 * cycle.
 */
import { toScreen } from '../geom/view.js';
import { colors, sizes } from './style.js';

/*
 * The closed path through world points `pts`. `opts`: {color, width, dash, alpha,
 * closed (default true)}.
 */
export function drawPath(ctx, view, pts, opts = {}) {
    if (!pts || pts.length < 2) return;
    ctx.save();
    ctx.globalAlpha = opts.alpha ?? 1;
    ctx.strokeStyle = opts.color || colors.design;
    ctx.lineWidth = opts.width || 1.5;
    ctx.lineJoin = 'round';
    ctx.lineCap = 'round';
    ctx.setLineDash(opts.dash || []);
    ctx.beginPath();
    pts.forEach((p, i) => {
        const q = toScreen(view, p);
        if (i === 0) ctx.moveTo(q[0], q[1]);
        else ctx.lineTo(q[0], q[1]);
    });
    if (opts.closed !== false) ctx.closePath();
    ctx.stroke();
    ctx.restore();
}

/* Target paths ({id: points}) in green. */
export function drawTargetPaths(ctx, view, paths, opts = {}) {
    const size = opts.size || sizes.normal;
    for (const pts of Object.values(paths || {}))
        drawPath(ctx, view, pts, { color: colors.target, width: size.target, alpha: 0.45 });
}

/* The current motion's marker paths ({id: points}) in the design colour. */
export function drawMotionPaths(ctx, view, paths, opts = {}) {
    const size = opts.size || sizes.normal;
    for (const pts of Object.values(paths || {}))
        drawPath(ctx, view, pts, { color: opts.color || colors.design, width: size.path,
            dash: opts.dash, alpha: opts.alpha ?? 1 });
}

/* Markers ({at}) as small filled diamonds with a white edge. */
export function drawMarkers(ctx, view, markers, opts = {}) {
    const size = opts.size || sizes.normal;
    const r = size.marker;
    ctx.save();
    ctx.fillStyle = opts.color || colors.design;
    ctx.strokeStyle = '#ffffff';
    ctx.lineWidth = 1;
    for (const m of markers) {
        const q = toScreen(view, m.at);
        ctx.beginPath();
        ctx.moveTo(q[0], q[1] - r - 1);
        ctx.lineTo(q[0] + r + 1, q[1]);
        ctx.lineTo(q[0], q[1] + r + 1);
        ctx.lineTo(q[0] - r - 1, q[1]);
        ctx.closePath();
        ctx.fill();
        ctx.stroke();
    }
    ctx.restore();
}
