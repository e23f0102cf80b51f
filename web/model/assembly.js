/*
 * The linkage-assembly document of FORMAT.md as the editor uses it: parse and check a
 * document into an indexed model (components, pins, motors and markers by id, which pins
 * carry motors, which motors are joint motors still to replace), and the world geometry
 * of a pose: where pins, component shapes, motors and markers are when the components
 * have given states. A pose is a Map from component id to [alpha, x, y]; poses come from
 * a linkage-motion document (model/motion.js) or, before one is loaded, from the
 * components' own states at t = 0.
 *
 * The model keeps the document it was made from untouched (`doc`), so fields it does not
 * know survive a round trip.
 */
import { transform } from '../geom/vec.js';
import { curvePolyline, nearestOnPolyline } from '../geom/shape.js';

/* A document that is not a usable assembly. `path` names the offending field. */
export class AssemblyError extends Error {
    constructor(path, message) {
        super(`${path}: ${message}`);
        this.name = 'AssemblyError';
        this.path = path;
        this.detail = message;
    }
}

function isNum(x) {
    return typeof x === 'number' && Number.isFinite(x);
}

function isPoint(p) {
    return Array.isArray(p) && p.length === 2 && isNum(p[0]) && isNum(p[1]);
}

function need(cond, path, message) {
    if (!cond) throw new AssemblyError(path, message);
}

function points(list, path, min) {
    need(Array.isArray(list) && list.length >= min, path,
        `must be a list of at least ${min} [u, v] points`);
    list.forEach((p, i) => need(isPoint(p), `${path}[${i}]`, 'must be two numbers [u, v]'));
    return list.map((p) => [p[0], p[1]]);
}

function uniqueId(seen, id, path) {
    need(typeof id === 'string' && id.length > 0, `${path}.id`, 'must be a non-empty string');
    need(!seen.has(id), `${path}.id`, `'${id}' is used twice`);
}

/*
 * Parse `doc` (an object, already JSON-decoded) into a model. Throws AssemblyError for
 * anything FORMAT.md does not allow that the editor relies on: the format tag, ids, the
 * references between components, pins, motors and markers, and number shapes. The
 * constraint balance and the motion are the service's to check.
 */
export function parseAssembly(doc) {
    need(doc !== null && typeof doc === 'object' && !Array.isArray(doc), '$',
        'must be a JSON object');
    need(doc.format === 'linkage-assembly', 'format',
        `must be "linkage-assembly"${doc.format === 'linkage-motion'
            ? ' (this is a motion file, not a design)' : ''}`);
    need(doc.version === 1, 'version', 'must be 1');
    need(Number.isInteger(doc.samples) && doc.samples >= 8, 'samples',
        'must be a whole number of at least 8');
    need(Array.isArray(doc.components) && doc.components.length > 0, 'components',
        'must be a non-empty list');
    need(Array.isArray(doc.pins), 'pins', 'must be a list');
    need(doc.motors === undefined || Array.isArray(doc.motors), 'motors', 'must be a list');
    need(doc.markers === undefined || Array.isArray(doc.markers), 'markers',
        'must be a list');

    const compById = new Map();
    const components = doc.components.map((c, i) => {
        const path = `components[${i}]`;
        need(c && typeof c === 'object', path, 'must be an object');
        uniqueId(compById, c.id, path);
        need(Array.isArray(c.state) && c.state.length === 3 && c.state.every(isNum),
            `${path}.state`, 'must be three numbers [alpha, x, y]');
        const comp = {
            id: c.id,
            index: i,
            role: typeof c.role === 'string' ? c.role : 'link',
            fixed: c.fixed === true,
            state: [c.state[0], c.state[1], c.state[2]],
            segment: c.segment === undefined ? null : points(c.segment, `${path}.segment`, 2),
            outline: c.outline === undefined ? null : points(c.outline, `${path}.outline`, 3),
        };
        compById.set(comp.id, comp);
        return comp;
    });

    const pinById = new Map();
    const pins = doc.pins.map((p, i) => {
        const path = `pins[${i}]`;
        need(p && typeof p === 'object', path, 'must be an object');
        uniqueId(pinById, p.id, path);
        need(compById.has(p.a), `${path}.a`, `names no component ('${p.a}')`);
        need(compById.has(p.b), `${path}.b`, `names no component ('${p.b}')`);
        need(p.a !== p.b, `${path}.b`, 'a pin joins two different components');
        need(isPoint(p.qa), `${path}.qa`, 'must be two numbers [u, v]');
        need(isPoint(p.qb), `${path}.qb`, 'must be two numbers [u, v]');
        const pin = { id: p.id, index: i, a: p.a, qa: [p.qa[0], p.qa[1]], b: p.b,
            qb: [p.qb[0], p.qb[1]] };
        pinById.set(pin.id, pin);
        return pin;
    });

    const motorById = new Map();
    const motorByPin = new Map();
    const motors = (doc.motors || []).map((m, i) => {
        const path = `motors[${i}]`;
        need(m && typeof m === 'object', path, 'must be an object');
        uniqueId(motorById, m.id, path);
        need(pinById.has(m.pin), `${path}.pin`, `names no pin ('${m.pin}')`);
        let motor;
        if (m.angles !== undefined) {
            need(Array.isArray(m.angles) && m.angles.length === doc.samples &&
                m.angles.every(isNum), `${path}.angles`,
            `must be ${doc.samples} numbers, one per sample`);
            motor = { id: m.id, index: i, pin: m.pin, kind: 'joint', angles: m.angles };
        } else {
            need(isNum(m.speed), `${path}.speed`, 'a motor needs "angles" or "speed"');
            motor = { id: m.id, index: i, pin: m.pin, kind: 'crank', speed: m.speed,
                offset: isNum(m.offset) ? m.offset : 0 };
        }
        if (m.id === doc.driver) motor.kind = 'driver';
        motorById.set(motor.id, motor);
        motorByPin.set(motor.pin, motor);
        return motor;
    });
    need(doc.driver === undefined || motorById.has(doc.driver), 'driver',
        `names no motor ('${doc.driver}')`);
    if (doc.driver !== undefined)
        need(motorById.get(doc.driver).kind === 'driver', 'driver',
            'the phase driver needs a "speed"');

    const markerById = new Map();
    const markers = (doc.markers || []).map((m, i) => {
        const path = `markers[${i}]`;
        need(m && typeof m === 'object', path, 'must be an object');
        uniqueId(markerById, m.id, path);
        need(compById.has(m.component), `${path}.component`,
            `names no component ('${m.component}')`);
        need(isPoint(m.q), `${path}.q`, 'must be two numbers [u, v]');
        const marker = { id: m.id, index: i, component: m.component, q: [m.q[0], m.q[1]] };
        markerById.set(marker.id, marker);
        return marker;
    });

    const pinsOf = new Map(components.map((c) => [c.id, []]));
    for (const p of pins) {
        pinsOf.get(p.a).push({ pin: p, q: p.qa });
        pinsOf.get(p.b).push({ pin: p, q: p.qb });
    }
    doc.components.forEach((c, i) => {
        const comp = components[i];
        comp.layer = Number.isInteger(c.layer) && c.layer >= 0 ? c.layer : null;
        comp.shape = readShape(c.shape, comp, pinById);
        comp.curve = comp.shape ? curveOf(comp) : null;
    });

    return {
        doc,
        name: typeof doc.name === 'string' && doc.name ? doc.name : 'untitled',
        units: typeof doc.units === 'string' ? doc.units : '',
        samples: doc.samples,
        components, compById,
        pins, pinById,
        motors, motorById, motorByPin,
        markers, markerById,
        driver: doc.driver === undefined ? null : doc.driver,
        target: doc.target && typeof doc.target === 'object' ? doc.target : null,
        pinsOf,
    };
}

/*
 * The "shape" field of a component (docs/FABRICATION.md "Shaped links"): {tension, pins,
 * tangents} with the local points of the named pins on this component, or null when the
 * field is absent or does not fit the component (then the part is drawn straight, as
 * the service treats it).
 */
function readShape(sh, comp, pinById) {
    if (!sh || typeof sh !== 'object' || !Array.isArray(sh.pins) || !Array.isArray(sh.tangents) ||
        sh.pins.length < 2 || sh.pins.length !== sh.tangents.length || comp.outline)
        return null;
    const tension = sh.tension === undefined ? 1 : sh.tension;
    if (!isNum(tension) || tension < 0 || !sh.tangents.every(isNum)) return null;
    const pts = [];
    for (const id of sh.pins) {
        const p = pinById.get(id);
        if (!p || (p.a !== comp.id && p.b !== comp.id)) return null;
        pts.push(p.a === comp.id ? p.qa : p.qb);
    }
    return { tension, pins: [...sh.pins], tangents: [...sh.tangents], points: pts };
}

/*
 * The drawn curve of a shaped component in local coordinates: the polyline through its
 * pins, and `spurs`, straight bars from the ends of its segment that the curve misses to
 * the nearest point of the curve (as its fabricated part has them).
 */
function curveOf(comp) {
    const sh = comp.shape;
    const points = curvePolyline(sh.points, sh.tangents, sh.tension);
    const spurs = [];
    for (const e of comp.segment ? [comp.segment[0], comp.segment[comp.segment.length - 1]] : []) {
        const n = nearestOnPolyline(points, e);
        if (n.distance > 1e-9) spurs.push([n.point, [e[0], e[1]]]);
    }
    return { points, spurs };
}

/* The distinct depth layers of the model's components, ascending (docs/FABRICATION.md). */
export function modelLayers(model) {
    return [...new Set(model.components.map((c) => c.layer).filter((l) => l !== null))].sort((a, b) => a - b);
}

/* The number of shaped links (components with a "shape"). */
export function shapedCount(model) {
    return model.components.filter((c) => c.shape).length;
}

/* Ids of the joint motors (the ones motor replacement removes), in file order. */
export function jointMotorIds(model) {
    return model.motors.filter((m) => m.kind === 'joint').map((m) => m.id);
}

/* The motor on pin `pinId`, or null. */
export function motorOnPin(model, pinId) {
    return model.motorByPin.get(pinId) || null;
}

/* The pose at t = 0 from the components' own states. */
export function restPose(model) {
    return new Map(model.components.map((c) => [c.id, c.state]));
}

function stateOf(model, pose, id) {
    return pose.get(id) || model.compById.get(id).state;
}

/* World positions {a, b} of both sides of `pin` in `pose` (equal when the pin holds). */
export function pinWorld(model, pose, pin) {
    return {
        a: transform(stateOf(model, pose, pin.a), pin.qa),
        b: transform(stateOf(model, pose, pin.b), pin.qb),
    };
}

/*
 * The drawing shape of component `comp` in local coordinates: its curve when it is
 * shaped (with `spurs`, see curveOf), else its `segment`, else its `outline`, else the
 * polyline through its pins (a link without geometry), else a point at its origin.
 * {kind: 'curve' | 'segment' | 'outline' | 'polyline' | 'point', points, spurs?}.
 */
export function componentShape(model, comp) {
    if (comp.curve) return { kind: 'curve', points: comp.curve.points, spurs: comp.curve.spurs };
    if (comp.segment) return { kind: 'segment', points: comp.segment };
    if (comp.outline) return { kind: 'outline', points: comp.outline };
    const pts = (model.pinsOf.get(comp.id) || []).map((e) => e.q);
    if (pts.length >= 2) return { kind: 'polyline', points: pts };
    return { kind: 'point', points: pts.length ? pts : [[0, 0]] };
}

/* The shape of `comp` in world coordinates for `state`. */
export function componentWorld(model, comp, state) {
    const s = componentShape(model, comp);
    const w = { kind: s.kind, points: s.points.map((q) => transform(state, q)) };
    if (s.spurs) w.spurs = s.spurs.map((sp) => sp.map((q) => transform(state, q)));
    return w;
}

/* World position of `marker` in `pose`. */
export function markerWorld(model, pose, marker) {
    return transform(stateOf(model, pose, marker.component), marker.q);
}

/*
 * Everything the canvas draws and hit-tests for `pose`, in world coordinates:
 * components with their shapes, pins, motors (at their pin) and markers.
 */
export function sceneGeometry(model, pose) {
    const components = model.components.map((c) => {
        const w = componentWorld(model, c, stateOf(model, pose, c.id));
        const g = { id: c.id, role: c.role, fixed: c.fixed, kind: w.kind, points: w.points,
            layer: c.layer };
        if (w.spurs) g.spurs = w.spurs;
        return g;
    });
    const pins = model.pins.map((p) => {
        const w = pinWorld(model, pose, p);
        return { id: p.id, a: p.a, b: p.b, at: w.a };
    });
    const motors = model.motors.map((m) => {
        const p = model.pinById.get(m.pin);
        return { id: m.id, pin: m.pin, kind: m.kind, a: p.a, b: p.b,
            at: pinWorld(model, pose, p).a };
    });
    const markers = model.markers.map((m) => ({ id: m.id, component: m.component,
        at: markerWorld(model, pose, m) }));
    return { components, pins, motors, markers };
}

/* The components a pin of the crank-driver motor turns, for drawing the crank. */
export function driverInfo(model) {
    if (!model.driver) return null;
    const m = model.motorById.get(model.driver);
    const p = model.pinById.get(m.pin);
    return { motor: m, pin: p, crank: p.b, base: p.a };
}
