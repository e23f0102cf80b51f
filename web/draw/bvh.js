/*
 * The preview of a BVH chain in the "new design" form: the chain projected onto its
 * plane (model/bvh.js projectChain) at the first frame of the cycle as a bone polyline
 * with joint dots, faint copies at frames through the cycle, and the path of the chain's
 * end. Fitted to the canvas, y up. Takes the context, like every drawing function.
 */
import { colors } from './style.js';

/*
 * Draw `frames` ([[[u, v] per joint] per frame], the first is the highlighted one) on
 * `ctx` of `width` x `height` CSS pixels. Returns the mapping used, {scale, ox, oy}
 * (screen = [ox + scale u, oy - scale v]), or null when there is nothing to draw.
 */
export function drawBvhPreview(ctx, width, height, frames, opts = {}) {
    ctx.save();
    ctx.fillStyle = colors.background;
    ctx.fillRect(0, 0, width, height);
    if (!frames || !frames.length || frames[0].length < 2) {
        ctx.restore();
        return null;
    }
    let minX = Infinity, minY = Infinity, maxX = -Infinity, maxY = -Infinity;
    for (const f of frames)
        for (const p of f) {
            minX = Math.min(minX, p[0]);
            maxX = Math.max(maxX, p[0]);
            minY = Math.min(minY, p[1]);
            maxY = Math.max(maxY, p[1]);
        }
    const pad = 14;
    const scale = Math.min((width - 2 * pad) / Math.max(maxX - minX, 1e-9),
        (height - 2 * pad) / Math.max(maxY - minY, 1e-9));
    const ox = width / 2 - scale * (minX + maxX) / 2;
    const oy = height / 2 + scale * (minY + maxY) / 2;
    const S = (p) => [ox + scale * p[0], oy - scale * p[1]];
    const line = (pts) => {
        ctx.beginPath();
        pts.forEach((p, i) => {
            const q = S(p);
            if (i === 0) ctx.moveTo(q[0], q[1]);
            else ctx.lineTo(q[0], q[1]);
        });
    };
    ctx.lineCap = 'round';
    ctx.lineJoin = 'round';
    const ghosts = opts.ghosts ?? 12;
    const step = Math.max(1, Math.ceil(frames.length / ghosts));
    ctx.strokeStyle = colors.gridStrong;
    ctx.lineWidth = 2;
    for (let i = step; i < frames.length; i += step) {
        line(frames[i]);
        ctx.stroke();
    }
    ctx.strokeStyle = colors.target;
    ctx.lineWidth = 1.5;
    line(frames.map((f) => f[f.length - 1]));
    ctx.stroke();
    ctx.strokeStyle = colors.design;
    ctx.lineWidth = 4;
    line(frames[0]);
    ctx.stroke();
    ctx.fillStyle = colors.pinFill;
    ctx.strokeStyle = colors.pinStroke;
    ctx.lineWidth = 1.25;
    for (const p of frames[0]) {
        const q = S(p);
        ctx.beginPath();
        ctx.arc(q[0], q[1], 3.5, 0, 2 * Math.PI);
        ctx.fill();
        ctx.stroke();
    }
    ctx.restore();
    return { scale, ox, oy };
}
