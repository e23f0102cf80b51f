/*
 * Drawing the parts of a linkage on a 2D canvas context in CSS pixels (the caller has set
 * the pixel transform, see geom/view.js): components as rounded bars (segments and pin
 * polylines) or filled outlines, pins as small rings, motors as red dots, and the phase
 * driver's crank with the circle its handle turns on. World points are mapped with the
 * view passed in; nothing here looks up a canvas.
 */
import { toScreen } from '../geom/view.js';
import { colors, layerStyle, roleStyle, sizes } from './style.js';

function pathOf(ctx, view, pts, closed, spurs) {
    ctx.beginPath();
    pts.forEach((p, i) => {
        const q = toScreen(view, p);
        if (i === 0) ctx.moveTo(q[0], q[1]);
        else ctx.lineTo(q[0], q[1]);
    });
    if (closed) ctx.closePath();
    for (const sp of spurs || []) { /* a shaped link's straight bars to its segment ends */
        const a = toScreen(view, sp[0]), b = toScreen(view, sp[1]);
        ctx.moveTo(a[0], a[1]);
        ctx.lineTo(b[0], b[1]);
    }
}

/*
 * One component `comp` ({kind, points, spurs?, role, layer} in world coordinates, as from
 * sceneGeometry). Bars (segments, pin polylines and the curves of shaped links with their
 * spurs) are drawn as a dark stroke with a lighter core and round caps, outlines filled.
 * `opts`: {size, fill, stroke, alpha, highlight (a colour for a halo), layers (colour by
 * depth layer instead of role)}.
 */
export function drawComponent(ctx, view, comp, opts = {}) {
    const size = opts.size || sizes.normal;
    const st = opts.layers ? layerStyle(comp.layer) : roleStyle(comp.role);
    const fill = opts.fill || st.fill;
    const stroke = opts.stroke || st.stroke;
    ctx.save();
    ctx.globalAlpha = opts.alpha ?? 1;
    ctx.lineJoin = 'round';
    ctx.lineCap = 'round';
    if (comp.kind === 'outline') {
        if (opts.highlight) {
            pathOf(ctx, view, comp.points, true);
            ctx.strokeStyle = opts.highlight;
            ctx.lineWidth = size.outline + 6;
            ctx.stroke();
        }
        pathOf(ctx, view, comp.points, true);
        ctx.fillStyle = fill;
        ctx.fill();
        ctx.strokeStyle = stroke;
        ctx.lineWidth = size.outline;
        ctx.stroke();
    } else if (comp.kind === 'point') {
        const q = toScreen(view, comp.points[0]);
        ctx.beginPath();
        ctx.arc(q[0], q[1], size.bar / 2, 0, 2 * Math.PI);
        ctx.fillStyle = fill;
        ctx.fill();
        ctx.strokeStyle = stroke;
        ctx.lineWidth = 1;
        ctx.stroke();
    } else {
        if (opts.highlight) {
            pathOf(ctx, view, comp.points, false, comp.spurs);
            ctx.strokeStyle = opts.highlight;
            ctx.lineWidth = size.bar + 8;
            ctx.stroke();
        }
        pathOf(ctx, view, comp.points, false, comp.spurs);
        ctx.strokeStyle = stroke;
        ctx.lineWidth = size.bar;
        ctx.stroke();
        pathOf(ctx, view, comp.points, false, comp.spurs);
        ctx.strokeStyle = fill;
        ctx.lineWidth = Math.max(1, size.bar - 3);
        ctx.stroke();
    }
    ctx.restore();
}

/*
 * Every component, fixed ones (the body) first so bars are drawn over it; with
 * `opts.layers`, back to front by depth layer (components without one first), each in
 * its layer's colour.
 */
export function drawComponents(ctx, view, comps, opts = {}) {
    const depth = (c) => (c.layer === null || c.layer === undefined ? -1 : c.layer);
    const order = [...comps].sort(opts.layers ? (a, b) => depth(a) - depth(b)
        : (a, b) => (b.fixed ? 1 : 0) - (a.fixed ? 1 : 0));
    for (const c of order) {
        const extra = opts.highlight && opts.highlight[c.id];
        drawComponent(ctx, view, c, { ...opts, highlight: extra || null });
    }
}

/* Pins ({at}) as white rings. */
export function drawPins(ctx, view, pins, opts = {}) {
    const size = opts.size || sizes.normal;
    ctx.save();
    ctx.globalAlpha = opts.alpha ?? 1;
    ctx.fillStyle = colors.pinFill;
    ctx.strokeStyle = opts.stroke || colors.pinStroke;
    ctx.lineWidth = 1.25;
    for (const p of pins) {
        const q = toScreen(view, p.at);
        ctx.beginPath();
        ctx.arc(q[0], q[1], size.pin, 0, 2 * Math.PI);
        ctx.fill();
        ctx.stroke();
    }
    ctx.restore();
}

/*
 * Motors ({id, at, kind}) as red dots with a white ring; the phase driver and geared
 * cranks, which stay, as a dark ring instead. `selected` (a motor id) gets an amber halo,
 * `hover` a thin one.
 */
export function drawMotors(ctx, view, motors, opts = {}) {
    const size = opts.size || sizes.normal;
    ctx.save();
    for (const m of motors) {
        const q = toScreen(view, m.at);
        if (m.id === opts.selected || m.id === opts.hover) {
            ctx.beginPath();
            ctx.arc(q[0], q[1], size.motor + (m.id === opts.selected ? 5 : 3.5), 0, 2 * Math.PI);
            ctx.fillStyle = m.id === opts.selected ? colors.selection : 'rgba(245,158,11,0.45)';
            ctx.fill();
        }
        ctx.beginPath();
        ctx.arc(q[0], q[1], size.motor, 0, 2 * Math.PI);
        if (m.kind === 'joint') {
            ctx.fillStyle = colors.motor;
            ctx.fill();
            ctx.strokeStyle = colors.motorRing;
            ctx.lineWidth = Math.max(1, size.motor / 3.5);
            ctx.stroke();
        } else {
            ctx.fillStyle = colors.motorRing;
            ctx.fill();
            ctx.strokeStyle = colors.driver;
            ctx.lineWidth = Math.max(1.5, size.motor / 2.2);
            ctx.stroke();
        }
    }
    ctx.restore();
}

/*
 * The phase driver's crank: the circle its handle (the crank component's farthest shape
 * point from the axle) sweeps, a handle knob, and an arrow showing the turning sense.
 * `axle` and `handle` are world points; `direction` is +1 counter-clockwise, -1 clockwise.
 * Returns the circle's radius in CSS pixels (0 when too small to draw).
 */
export function drawCrank(ctx, view, axle, handle, direction = 1, opts = {}) {
    const size = opts.size || sizes.normal;
    const a = toScreen(view, axle);
    const h = toScreen(view, handle);
    const r = Math.hypot(h[0] - a[0], h[1] - a[1]);
    if (!(r > 2)) return 0;
    ctx.save();
    ctx.strokeStyle = colors.driver;
    ctx.globalAlpha = 0.55;
    ctx.lineWidth = 1.25;
    ctx.setLineDash([4, 4]);
    ctx.beginPath();
    ctx.arc(a[0], a[1], r, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.setLineDash([]);
    /* Arrow head a little ahead of the handle along the sense of turning (screen y is down). */
    const ang = Math.atan2(h[1] - a[1], h[0] - a[0]) - direction * 0.5;
    const tip = [a[0] + r * Math.cos(ang), a[1] + r * Math.sin(ang)];
    const tang = ang - direction * Math.PI / 2;
    const w = Math.max(3, size.motor * 0.9);
    ctx.globalAlpha = 0.8;
    ctx.fillStyle = colors.driver;
    ctx.beginPath();
    ctx.moveTo(tip[0] + w * Math.cos(tang), tip[1] + w * Math.sin(tang));
    ctx.lineTo(tip[0] + w * Math.cos(tang + 2.4), tip[1] + w * Math.sin(tang + 2.4));
    ctx.lineTo(tip[0] + w * Math.cos(tang - 2.4), tip[1] + w * Math.sin(tang - 2.4));
    ctx.closePath();
    ctx.fill();
    ctx.globalAlpha = 1;
    ctx.beginPath();
    ctx.arc(h[0], h[1], Math.max(2, size.pin + 1), 0, 2 * Math.PI);
    ctx.fillStyle = colors.driver;
    ctx.fill();
    ctx.restore();
    return r;
}
