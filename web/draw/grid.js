/*
 * The background of the design canvas: a square grid whose spacing is a power of ten
 * world units (with a stronger line every fifth) chosen so that lines are at least
 * `minPx` CSS pixels apart at the current zoom, and a scale bar.
 */
import { toScreen, toWorld, toScreenLength } from '../geom/view.js';
import { colors } from './style.js';

/* The grid spacing in world units for `view`: the smallest power of ten >= minPx. */
export function gridSpacing(view, minPx = 24) {
    const w = minPx / view.scale;
    return Math.pow(10, Math.ceil(Math.log10(w)));
}

/* Fill the background and draw the grid over the whole canvas. */
export function drawGrid(ctx, view, opts = {}) {
    ctx.save();
    ctx.fillStyle = opts.background || colors.background;
    ctx.fillRect(0, 0, view.width, view.height);
    if (opts.grid === false) {
        ctx.restore();
        return;
    }
    const step = gridSpacing(view, opts.minPx || 24);
    const lo = toWorld(view, [0, view.height]);
    const hi = toWorld(view, [view.width, 0]);
    ctx.lineWidth = 1;
    for (const strong of [false, true]) {
        ctx.strokeStyle = strong ? colors.gridStrong : colors.grid;
        ctx.beginPath();
        for (let i = Math.ceil(lo[0] / step); i * step <= hi[0]; i++) {
            if ((i % 5 === 0) !== strong) continue;
            const x = Math.round(toScreen(view, [i * step, 0])[0]) + 0.5;
            ctx.moveTo(x, 0);
            ctx.lineTo(x, view.height);
        }
        for (let i = Math.ceil(lo[1] / step); i * step <= hi[1]; i++) {
            if ((i % 5 === 0) !== strong) continue;
            const y = Math.round(toScreen(view, [0, i * step])[1]) + 0.5;
            ctx.moveTo(0, y);
            ctx.lineTo(view.width, y);
        }
        ctx.stroke();
    }
    ctx.restore();
}

/* A scale bar in the lower left: a grid step's length with its value and `units`. */
export function drawScaleBar(ctx, view, units = '') {
    const step = gridSpacing(view, 60) ;
    const len = toScreenLength(view, step);
    const x = 14, y = view.height - 14;
    ctx.save();
    ctx.strokeStyle = colors.muted;
    ctx.fillStyle = colors.muted;
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(x, y - 5);
    ctx.lineTo(x, y);
    ctx.lineTo(x + len, y);
    ctx.lineTo(x + len, y - 5);
    ctx.stroke();
    ctx.font = '12px system-ui, sans-serif';
    ctx.textBaseline = 'bottom';
    ctx.fillText(`${+step.toPrecision(3)} ${units}`.trim(), x + 4, y - 4);
    ctx.restore();
}
