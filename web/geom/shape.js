/*
 * Spline-shaped links as the service computes them (include/lk/shape.h, docs/
 * FABRICATION.md "Shaped links"): a curve through a link's pin points in order, one cubic
 * Hermite span between consecutive points, with the unit tangent at point i at local
 * angle theta[i] scaled by tension x the span's chord length. Pure functions of local
 * points; the model (model/assembly.js) turns the result into world coordinates.
 */

/* The four Bezier control points of span `i` of the curve through `pts`. */
export function spanBezier(pts, theta, tension, i) {
    const a = pts[i], b = pts[i + 1];
    const len = Math.hypot(b[0] - a[0], b[1] - a[1]) * tension;
    const m0 = [len * Math.cos(theta[i]), len * Math.sin(theta[i])];
    const m1 = [len * Math.cos(theta[i + 1]), len * Math.sin(theta[i + 1])];
    return [
        [a[0], a[1]],
        [a[0] + m0[0] / 3, a[1] + m0[1] / 3],
        [b[0] - m1[0] / 3, b[1] - m1[1] / 3],
        [b[0], b[1]],
    ];
}

/* The point of a cubic Bezier `c` at parameter t in [0, 1]. */
export function bezierPoint(c, t) {
    const u = 1 - t;
    const w = [u * u * u, 3 * u * u * t, 3 * u * t * t, t * t * t];
    return [
        w[0] * c[0][0] + w[1] * c[1][0] + w[2] * c[2][0] + w[3] * c[3][0],
        w[0] * c[0][1] + w[1] * c[1][1] + w[2] * c[2][1] + w[3] * c[3][1],
    ];
}

/*
 * The curve as a polyline: `perSpan` pieces per span (default 32), passing exactly
 * through every point of `pts`.
 */
export function curvePolyline(pts, theta, tension, perSpan = 32) {
    const out = [[pts[0][0], pts[0][1]]];
    for (let i = 0; i + 1 < pts.length; i++) {
        const c = spanBezier(pts, theta, tension, i);
        for (let k = 1; k < perSpan; k++) out.push(bezierPoint(c, k / perSpan));
        out.push([pts[i + 1][0], pts[i + 1][1]]);
    }
    return out;
}

/* The nearest point of the polyline `poly` to `p`, and its distance: {point, distance}. */
export function nearestOnPolyline(poly, p) {
    let best = { point: poly[0], distance: Infinity };
    for (let i = 0; i + 1 < poly.length; i++) {
        const a = poly[i], b = poly[i + 1];
        const dx = b[0] - a[0], dy = b[1] - a[1];
        const l2 = dx * dx + dy * dy;
        const t = l2 > 0 ? Math.max(0, Math.min(1, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2)) : 0;
        const q = [a[0] + t * dx, a[1] + t * dy];
        const d = Math.hypot(p[0] - q[0], p[1] - q[1]);
        if (d < best.distance) best = { point: q, distance: d };
    }
    if (poly.length === 1) best = { point: poly[0], distance: Math.hypot(p[0] - poly[0][0], p[1] - poly[0][1]) };
    return best;
}
