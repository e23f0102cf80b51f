/*
 * Hit-testing on the design canvas in world coordinates: the distance from a point to a
 * segment, a polyline and a polygon, and the pick of what lies under the pointer among
 * motors (pins with a motor), markers and components (their segment, pin polyline,
 * curve or outline). The geometry comes from model/assembly.js sceneGeometry(); tolerances are
 * world lengths (a few CSS pixels turned into world units by the view).
 */
import { distance } from './vec.js';

/* Distance from `p` to the segment `a`-`b` (a point when they coincide). */
export function distToSegment(p, a, b) {
    const dx = b[0] - a[0];
    const dy = b[1] - a[1];
    const l2 = dx * dx + dy * dy;
    let t = l2 > 0 ? ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2 : 0;
    t = Math.max(0, Math.min(1, t));
    return Math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
}

/* Distance from `p` to the polyline through `pts` (closed: back to the first point). */
export function distToPolyline(p, pts, closed = false) {
    if (!pts.length) return Infinity;
    if (pts.length === 1) return distance(p, pts[0]);
    let d = Infinity;
    const n = closed ? pts.length : pts.length - 1;
    for (let i = 0; i < n; i++) d = Math.min(d, distToSegment(p, pts[i], pts[(i + 1) % pts.length]));
    return d;
}

/* Whether `p` lies inside the polygon `pts` (even-odd rule; the boundary may go either way). */
export function pointInPolygon(p, pts) {
    let inside = false;
    for (let i = 0, j = pts.length - 1; i < pts.length; j = i++) {
        const a = pts[i], b = pts[j];
        if ((a[1] > p[1]) !== (b[1] > p[1]) &&
            p[0] < ((b[0] - a[0]) * (p[1] - a[1])) / (b[1] - a[1]) + a[0])
            inside = !inside;
    }
    return inside;
}

/* Distance from `p` to the filled polygon `pts`: 0 inside, else to its boundary. */
export function distToPolygon(p, pts) {
    return pts.length >= 3 && pointInPolygon(p, pts) ? 0 : distToPolyline(p, pts, true);
}

/* Distance from `p` to a component shape {kind, points} as drawn. */
export function distToShape(p, shape) {
    switch (shape.kind) {
    case 'outline':
        return distToPolygon(p, shape.points);
    case 'segment':
    case 'polyline':
        return distToPolyline(p, shape.points, false);
    case 'curve': /* a shaped link: its curve and the spurs to its segment ends */
        return Math.min(distToPolyline(p, shape.points, false),
            ...(shape.spurs || []).map((sp) => distToSegment(p, sp[0], sp[1])));
    default:
        return shape.points.length ? distance(p, shape.points[0]) : Infinity;
    }
}

/*
 * What lies under world point `p` in `scene` ({components, motors, markers} as from
 * sceneGeometry). Within `tol` (world units) a motor wins over a marker, a marker over a
 * component; among components a bar (segment or polyline) within `tol` wins over an
 * outline the point is inside, so a bone in front of the body is picked rather than the
 * body; ties go to the nearest, then to the one drawn last (on top). `kinds` limits the
 * search, e.g. ['component']. `motorFilter(motor)` can exclude motors (the phase
 * driver, which is never replaced). Returns {kind, id, distance} or null.
 */
export function hitTest(scene, p, tol, kinds = ['motor', 'marker', 'component'],
    motorFilter = () => true) {
    if (kinds.includes('motor')) {
        let best = null;
        for (const m of scene.motors || []) {
            if (!motorFilter(m)) continue;
            const d = distance(p, m.at);
            if (d <= tol && (!best || d < best.distance))
                best = { kind: 'motor', id: m.id, distance: d };
        }
        if (best) return best;
    }
    if (kinds.includes('marker')) {
        let best = null;
        for (const m of scene.markers || []) {
            const d = distance(p, m.at);
            if (d <= tol && (!best || d < best.distance))
                best = { kind: 'marker', id: m.id, distance: d };
        }
        if (best) return best;
    }
    if (kinds.includes('component')) {
        let best = null;
        let bestRank = Infinity;
        const comps = scene.components || [];
        for (let i = comps.length - 1; i >= 0; i--) {
            const c = comps[i];
            const d = distToShape(p, c);
            if (d > tol) continue;
            const rank = c.kind === 'outline' && d === 0 ? 1 : 0;
            if (rank < bestRank || (rank === bestRank && d < best.distance)) {
                best = { kind: 'component', id: c.id, distance: d };
                bestRank = rank;
            }
        }
        return best;
    }
    return null;
}
