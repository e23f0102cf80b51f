/*
 * The candidate overlay: how the design would look and move with a candidate link
 * committed, drawn over the current design in the candidate colour. The whole candidate
 * assembly is drawn as a translucent ghost, its new link solid with its two pins, and its
 * marker paths dashed, so the designer sees both the new bar and the change of motion.
 * Before a candidate's motion is known, drawLinkHint() shows the bar alone between its
 * two points on the current pose.
 */
import { toScreen } from '../geom/view.js';
import { drawComponent } from './links.js';
import { drawMotionPaths, drawMarkers } from './markers.js';
import { colors, sizes } from './style.js';

/*
 * `overlay`: {geometry (sceneGeometry of the candidate at the current time), link (id of
 * the new component), paths (its marker paths)}.
 */
export function drawCandidateOverlay(ctx, view, overlay, opts = {}) {
    const size = opts.size || sizes.normal;
    const g = overlay.geometry;
    drawMotionPaths(ctx, view, overlay.paths, { size, color: colors.candidate, dash: [6, 4],
        alpha: 0.9 });
    for (const c of g.components) {
        if (c.id === overlay.link || c.fixed) continue;
        drawComponent(ctx, view, c, { size, fill: 'rgba(240,171,252,0.5)',
            stroke: colors.candidate, alpha: 0.4 });
    }
    const link = g.components.find((c) => c.id === overlay.link);
    if (link) drawComponent(ctx, view, link, { size, fill: '#f5d0fe', stroke: colors.candidate,
        highlight: 'rgba(192,38,211,0.25)' });
    ctx.save();
    ctx.fillStyle = '#ffffff';
    ctx.strokeStyle = colors.candidate;
    ctx.lineWidth = 2;
    for (const p of g.pins) {
        if (p.a !== overlay.link && p.b !== overlay.link) continue;
        const q = toScreen(view, p.at);
        ctx.beginPath();
        ctx.arc(q[0], q[1], size.pin + 1, 0, 2 * Math.PI);
        ctx.fill();
        ctx.stroke();
    }
    ctx.restore();
    drawMarkers(ctx, view, g.markers, { size, color: colors.candidate });
}

/* A candidate bar from world point `pa` to `pb`, dashed, before its motion is known. */
export function drawLinkHint(ctx, view, pa, pb, opts = {}) {
    const size = opts.size || sizes.normal;
    const a = toScreen(view, pa);
    const b = toScreen(view, pb);
    ctx.save();
    ctx.strokeStyle = colors.candidate;
    ctx.lineWidth = Math.max(2, size.bar - 3);
    ctx.lineCap = 'round';
    ctx.setLineDash([size.bar, size.bar * 0.8]);
    ctx.beginPath();
    ctx.moveTo(a[0], a[1]);
    ctx.lineTo(b[0], b[1]);
    ctx.stroke();
    ctx.restore();
}

/*
 * An auxiliary dyad being placed: bars from world point `pa` to the `joint` and on to
 * `pb` in the auxiliary colour, with the picked points and the joint as pins. `joint`
 * null (the links cannot reach at this pose) draws the points alone.
 */
export function drawDyad(ctx, view, pa, joint, pb, opts = {}) {
    const size = opts.size || sizes.normal;
    ctx.save();
    ctx.lineCap = 'round';
    if (joint && pb) {
        for (const [w, c] of [[size.bar, '#7e22ce'], [size.bar - 3, '#e9d5ff']]) {
            ctx.strokeStyle = c;
            ctx.lineWidth = w;
            ctx.beginPath();
            const a = toScreen(view, pa), j = toScreen(view, joint), b = toScreen(view, pb);
            ctx.moveTo(a[0], a[1]);
            ctx.lineTo(j[0], j[1]);
            ctx.lineTo(b[0], b[1]);
            ctx.stroke();
        }
    }
    ctx.fillStyle = '#ffffff';
    ctx.strokeStyle = '#7e22ce';
    ctx.lineWidth = 2;
    for (const p of [pa, joint, pb]) {
        if (!p) continue;
        const q = toScreen(view, p);
        ctx.beginPath();
        ctx.arc(q[0], q[1], size.pin + 1.5, 0, 2 * Math.PI);
        ctx.fill();
        ctx.stroke();
    }
    ctx.restore();
}
