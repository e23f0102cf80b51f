/*
 * Auxiliary links (PAPER.md section 4.1, "Adding Auxiliary Links"): two links joined at a
 * free joint and pinned to points qa on component a and qb on component b. They add no
 * motion of their own; their shape only follows a and b. The service builds them
 * (POST /designs/{id}/steps {"auxiliary": {a, qa, b, qb, joint?}}); here the editor
 * previews the dyad: the default joint the service picks (the far corner of the right
 * isosceles triangle over a-b, on the side away from the pins' centroid, as
 * lk_auxiliary_default_joint does), and the joint at any pose as the intersection of the
 * two link circles on the side it starts on.
 */
import { transform } from '../geom/vec.js';

/* The service's default joint for points `wa`, `wb` (world, t = 0) and pin centroid `c`. */
export function defaultJoint(wa, wb, c) {
    const mx = 0.5 * (wa[0] + wb[0]), my = 0.5 * (wa[1] + wb[1]);
    let nx = -(wb[1] - wa[1]) * 0.5, ny = (wb[0] - wa[0]) * 0.5;
    if (nx * (mx - c[0]) + ny * (my - c[1]) < 0) {
        nx = -nx;
        ny = -ny;
    }
    return [mx + nx, my + ny];
}

/* The centroid of the pins' world positions (side a) at rest. */
export function pinCentroid(model) {
    if (!model.pins.length) return [0, 0];
    let x = 0, y = 0;
    for (const p of model.pins) {
        const w = transform(model.compById.get(p.a).state, p.qa);
        x += w[0];
        y += w[1];
    }
    return [x / model.pins.length, y / model.pins.length];
}

/*
 * The dyad for points qa on `a` and qb on `b` of `model` at rest: {wa, wb, joint, la, lb,
 * side}, `side` the sign of the joint relative to the line a -> b.
 */
export function planDyad(model, a, qa, b, qb, joint = null) {
    const wa = transform(model.compById.get(a).state, qa);
    const wb = transform(model.compById.get(b).state, qb);
    const j = joint || defaultJoint(wa, wb, pinCentroid(model));
    const la = Math.hypot(j[0] - wa[0], j[1] - wa[1]);
    const lb = Math.hypot(j[0] - wb[0], j[1] - wb[1]);
    const side = Math.sign((wb[0] - wa[0]) * (j[1] - wa[1]) - (wb[1] - wa[1]) * (j[0] - wa[0])) || 1;
    return { wa, wb, joint: j, la, lb, side };
}

/*
 * The joint of a dyad with link lengths `la` (from `pa`) and `lb` (from `pb`) on `side`
 * of the line pa -> pb; null when the links cannot reach (the points are too far apart
 * or too close).
 */
export function dyadJoint(pa, pb, la, lb, side) {
    const dx = pb[0] - pa[0], dy = pb[1] - pa[1];
    const d = Math.hypot(dx, dy);
    if (d === 0 || d > la + lb + 1e-12 || d < Math.abs(la - lb) - 1e-12) return null;
    const x = (la * la - lb * lb + d * d) / (2 * d);
    const hh = Math.sqrt(Math.max(0, la * la - x * x));
    const ux = dx / d, uy = dy / d;
    return [pa[0] + x * ux - side * hh * uy, pa[1] + x * uy + side * hh * ux];
}
