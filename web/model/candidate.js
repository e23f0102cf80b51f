/*
 * Motor replacement as PAPER.md section 4.1 describes it, on the client side for
 * previews: "remove one motor, add a link". A candidate from the service ({motor, a, qa,
 * b, qb, length, marker_rms, sigma_min_min, ...}) names the motor to drop and the local
 * points on components a and b that a new link of `length` joins. The service commits
 * it for real; the editor builds the same assembly here only to draw and animate the
 * candidate when the answer carried no motion or assembly of its own.
 */
import { distance, transform } from '../geom/vec.js';
import { parseAssembly } from './assembly.js';
import { simulate } from '../geom/solve.js';
import { unwrapMotion } from './motion.js';

function freshId(taken, base) {
    if (!taken.has(base)) return base;
    for (let i = 2; ; i++) if (!taken.has(`${base}-${i}`)) return `${base}-${i}`;
}

/*
 * The FORMAT.md document `doc` with candidate `cand` applied: the motor removed, a
 * component of role "link" added at its t = 0 pose (from a's point to b's point), and two
 * pins joining it to `a` at `qa` and to `b` at `qb`. Returns {doc, link, pins: [pa, pb]}
 * with the new ids. Throws on a candidate that names unknown parts.
 */
export function applyCandidate(doc, cand) {
    const model = parseAssembly(doc);
    const ca = model.compById.get(cand.a);
    const cb = model.compById.get(cand.b);
    if (!ca || !cb) throw new Error(`candidate joins unknown components '${cand.a}', '${cand.b}'`);
    if (!model.motorById.has(cand.motor)) throw new Error(`no motor '${cand.motor}'`);
    const xa = transform(ca.state, cand.qa);
    const xb = transform(cb.state, cand.qb);
    const len = Number.isFinite(cand.length) && cand.length > 0 ? cand.length : distance(xa, xb);
    const ids = new Set([...model.compById.keys()]);
    const pinIds = new Set([...model.pinById.keys()]);
    const link = freshId(ids, 'link');
    const pa = freshId(pinIds, `${link}-${cand.a}`);
    pinIds.add(pa);
    const pb = freshId(pinIds, `${link}-${cand.b}`);
    const out = JSON.parse(JSON.stringify(doc));
    out.motors = out.motors.filter((m) => m.id !== cand.motor);
    out.components.push({
        id: link,
        state: [Math.atan2(xb[1] - xa[1], xb[0] - xa[0]), xa[0], xa[1]],
        role: 'link',
        segment: [[0, 0], [len, 0]],
    });
    out.pins.push({ id: pa, a: cand.a, qa: [...cand.qa], b: link, qb: [0, 0] });
    out.pins.push({ id: pb, a: cand.b, qa: [...cand.qb], b: link, qb: [len, 0] });
    return { doc: out, link, pins: [pa, pb] };
}

/*
 * What the editor needs to show candidate `cand` made on design document `doc`:
 * {model, motion, link, preview} where `preview` is true when the motion was computed
 * here rather than sent by the service. Uses the candidate's own assembly and motion
 * when the answer has them.
 */
export function candidateView(doc, cand) {
    let built;
    if (cand.assembly && cand.assembly.format === 'linkage-assembly') {
        const m = parseAssembly(cand.assembly);
        const added = m.components.filter((c) => !doc.components.some((d) => d.id === c.id));
        built = { doc: cand.assembly, link: added.length ? added[added.length - 1].id : null };
    } else {
        built = applyCandidate(doc, cand);
    }
    const model = parseAssembly(built.doc);
    let motion = unwrapMotion(cand.motion);
    let preview = false;
    if (!motion) {
        motion = simulate(model);
        preview = true;
    }
    return { model, motion, link: built.link, preview };
}
