/*
 * The whole design canvas in one call: background grid, target and current marker
 * paths, components, the driver crank, pins, motors, markers, the designer's selection
 * (motor and the two components to connect), and a candidate overlay. Used for the main
 * canvas and, with the compact style and no grid, for the gallery's small canvases.
 */
import { componentShape, driverInfo, sceneGeometry } from '../model/assembly.js';
import { transform } from '../geom/vec.js';
import { drawComponents, drawCrank, drawMotors, drawPins } from './links.js';
import { drawMarkers, drawMotionPaths, drawTargetPaths } from './markers.js';
import { drawCandidateOverlay, drawDyad, drawLinkHint } from './overlay.js';
import { drawGrid, drawScaleBar } from './grid.js';
import { colors, sizes } from './style.js';

/* The crank handle: the point of the crank's shape farthest from its axle. */
export function crankHandle(model, pose) {
    const d = driverInfo(model);
    if (!d) return null;
    const crank = model.compById.get(d.crank);
    const st = pose.get(crank.id) || crank.state;
    const axle = transform(st, d.pin.qb);
    let best = null, bestD = 0;
    for (const q of componentShape(model, crank).points) {
        const p = transform(st, q);
        const dd = Math.hypot(p[0] - axle[0], p[1] - axle[1]);
        if (dd > bestD) {
            best = p;
            bestD = dd;
        }
    }
    const speed = d.motor.speed || 1;
    return best ? { axle, handle: best, direction: speed >= 0 ? 1 : -1 } : null;
}

/*
 * Draw `scene` on `ctx` through `view`. `scene`: {model, pose, targetPaths,
 * motionPaths, selection: {motor, a, b, hoverMotor, hoverComponent}, overlay (see
 * draw/overlay.js), hint: {pa, pb}, dyad: {pa, joint, pb} (an auxiliary link being
 * placed), compact, grid, units, layers (colour the components by depth layer)}.
 * Returns the scene geometry
 * (for hit-testing what was drawn).
 */
export function drawScene(ctx, view, scene) {
    const size = scene.compact ? sizes.compact : sizes.normal;
    const g = scene.geometry || sceneGeometry(scene.model, scene.pose);
    const sel = scene.selection || {};
    drawGrid(ctx, view, { grid: scene.grid !== false && !scene.compact });
    drawTargetPaths(ctx, view, scene.targetPaths, { size });
    drawMotionPaths(ctx, view, scene.motionPaths, { size });
    const highlight = {};
    if (sel.hoverComponent) highlight[sel.hoverComponent] = 'rgba(245,158,11,0.35)';
    if (sel.a) highlight[sel.a] = 'rgba(245,158,11,0.7)';
    if (sel.b) highlight[sel.b] = 'rgba(245,158,11,0.7)';
    drawComponents(ctx, view, g.components, { size, highlight, layers: !!scene.layers,
        alpha: scene.overlay ? 0.45 : 1 });
    const crank = crankHandle(scene.model, scene.pose);
    if (crank) drawCrank(ctx, view, crank.axle, crank.handle, crank.direction, { size });
    drawPins(ctx, view, g.pins, { size });
    if (scene.overlay) drawCandidateOverlay(ctx, view, scene.overlay, { size });
    else if (scene.hint) drawLinkHint(ctx, view, scene.hint.pa, scene.hint.pb, { size });
    if (scene.dyad) drawDyad(ctx, view, scene.dyad.pa, scene.dyad.joint, scene.dyad.pb, { size });
    drawMotors(ctx, view, g.motors, { size, selected: sel.motor, hover: sel.hoverMotor });
    drawMarkers(ctx, view, g.markers, { size, color: colors.design });
    if (!scene.compact && scene.scaleBar !== false) drawScaleBar(ctx, view, scene.units || scene.model.units);
    return g;
}
