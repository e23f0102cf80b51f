/*
 * BVH motion capture in the browser, for the "new design" flow: the parser (HIERARCHY
 * with ROOT, JOINT, End Site, OFFSET and CHANNELS in any order and count; MOTION with one
 * line of numbers per frame), forward kinematics, chains of joints, and the projection of
 * a chain onto a plane of the body frame, the way the service's importer does it
 * (server/io/bvh.c, docs/FABRICATION.md "BVH import"), for the preview. The service parses
 * the file again and is the authority; errors here carry the same line numbers.
 *
 * An End Site is named "<parent>:end". Rotations compose in the order of each joint's own
 * CHANNELS line (degrees); world = parent world x local.
 */

export class BvhError extends Error {
    constructor(line, message) {
        super(`line ${line}: ${message}`);
        this.name = 'BvhError';
        this.line = line;
        this.detail = message;
    }
}

const CHANNELS = ['Xposition', 'Yposition', 'Zposition', 'Xrotation', 'Yrotation', 'Zrotation'];

/* Tokens by line: next() crosses lines, onLine() stays on the current one. */
class Lexer {
    constructor(text) {
        this.lines = text.replace(/^\uFEFF/, '').split(/\r\n|\n|\r/);
        this.li = 0;
        this.toks = this.split(0);
        this.ti = 0;
    }

    split(i) {
        return i < this.lines.length ? this.lines[i].split(/[ \t\f\v]+/).filter((t) => t) : [];
    }

    get line() {
        return this.li + 1;
    }

    next() {
        while (this.ti >= this.toks.length) {
            if (this.li + 1 >= this.lines.length) return null;
            this.li++;
            this.toks = this.split(this.li);
            this.ti = 0;
        }
        return { s: this.toks[this.ti++], line: this.li + 1 };
    }

    onLine() {
        return this.ti < this.toks.length ? { s: this.toks[this.ti++], line: this.li + 1 } : null;
    }

    /* The rest of the current line is done; the next token is on a later line. */
    endLine() {
        this.ti = this.toks.length;
    }
}

function num(s) {
    if (!/^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$/.test(s)) return NaN;
    return Number(s);
}

function quote(s) {
    return s.length > 40 ? `${s.slice(0, 40)}...` : s;
}

/*
 * Parse BVH `text`. `opts.motion === false` stops after the hierarchy and the MOTION
 * header (for listing joints quickly). Returns {joints: [{name, parent, endSite, line,
 * offset, channels, first, depth}], channels, frames, frameTime, data (Float64Array of
 * frames x channels, or null)}. Throws BvhError.
 */
export function parseBvh(text, opts = {}) {
    const lx = new Lexer(text);
    const joints = [];
    let nch = 0;
    const fail = (line, msg) => { throw new BvhError(line, msg); };
    let t = lx.next();
    if (!t) fail(1, 'the file is empty');
    if (t.s !== 'HIERARCHY') fail(t.line, `expected HIERARCHY, got '${quote(t.s)}'`);

    function add(name, parent, endSite, line) {
        const depth = parent < 0 ? 0 : joints[parent].depth + 1;
        joints.push({ name, parent, endSite, line, offset: [0, 0, 0], channels: [], first: 0, depth });
        return joints.length - 1;
    }

    function node(self, depth) {
        const j = joints[self];
        if (depth > 256) fail(j.line, 'hierarchy nested deeper than 256 levels');
        let tk = lx.next();
        if (!tk) fail(lx.line, 'file ends inside the hierarchy');
        if (tk.s !== '{') fail(tk.line, `expected '{', got '${quote(tk.s)}'`);
        let haveOffset = false, haveChannels = false, children = 0;
        for (;;) {
            tk = lx.next();
            if (!tk) fail(lx.line, "file ends inside the hierarchy (missing '}')");
            if (tk.s === '}') {
                if (!haveOffset) fail(tk.line, `'${j.name}' has no OFFSET`);
                if (!j.endSite && children === 0) fail(tk.line, `joint '${j.name}' has no children and no End Site`);
                return;
            }
            if (tk.s === 'OFFSET') {
                if (haveOffset) fail(tk.line, `second OFFSET in '${j.name}'`);
                for (let k = 0; k < 3; k++) {
                    const v = lx.onLine();
                    if (!v) fail(tk.line, `OFFSET needs 3 numbers, got ${k}`);
                    const x = num(v.s);
                    if (!Number.isFinite(x)) fail(v.line, `OFFSET value '${quote(v.s)}' is not a number`);
                    j.offset[k] = x;
                }
                if (lx.onLine()) fail(tk.line, 'OFFSET has more than 3 numbers');
                haveOffset = true;
            } else if (tk.s === 'CHANNELS') {
                if (j.endSite) fail(tk.line, 'an End Site has no CHANNELS');
                if (haveChannels || children) fail(tk.line, `CHANNELS of '${j.name}' misplaced or repeated`);
                const v = lx.onLine();
                const n = v ? num(v.s) : NaN;
                if (!Number.isInteger(n) || n < 0 || n > 6) fail(tk.line, 'CHANNELS needs a count from 0 to 6');
                const names = [];
                for (let c = lx.onLine(); c; c = lx.onLine()) {
                    const k = CHANNELS.indexOf(c.s);
                    if (k < 0) fail(c.line, `unknown channel '${quote(c.s)}'`);
                    if (names.includes(k)) fail(c.line, `channel '${quote(c.s)}' listed twice`);
                    names.push(k);
                }
                if (names.length !== n) fail(tk.line, `CHANNELS ${n} lists ${names.length} channel names`);
                j.channels = names;
                j.first = nch;
                nch += n;
                haveChannels = true;
            } else if (tk.s === 'JOINT' || tk.s === 'End') {
                if (j.endSite) fail(tk.line, 'an End Site cannot have children');
                if (!haveOffset) fail(tk.line, `'${j.name}' needs its OFFSET before its children`);
                const isEnd = tk.s === 'End';
                const nm = lx.onLine();
                if (!nm) fail(tk.line, isEnd ? "expected 'End Site'" : 'JOINT needs a name');
                if (isEnd && nm.s !== 'Site') fail(tk.line, `expected 'End Site', got 'End ${quote(nm.s)}'`);
                let name = nm.s;
                if (isEnd) name = `${j.name}:end`;
                else {
                    if (name === '{' || name === '}') fail(tk.line, 'JOINT needs a name');
                    const dup = joints.find((x) => x.name === name);
                    if (dup) fail(tk.line, `joint name '${name}' used twice (first on line ${dup.line})`);
                }
                node(add(name, self, isEnd, tk.line), depth + 1);
                children++;
            } else {
                fail(tk.line, `unexpected '${quote(tk.s)}' in the hierarchy (inside '${j.name.slice(0, 40)}')`);
            }
        }
    }

    for (;;) {
        t = lx.next();
        if (!t) fail(lx.line, 'the file ends before MOTION');
        if (t.s === 'MOTION') break;
        if (t.s !== 'ROOT') fail(t.line, `expected ROOT or MOTION, got '${quote(t.s)}'`);
        const nm = lx.onLine();
        if (!nm) fail(t.line, 'ROOT needs a name');
        node(add(nm.s, -1, false, t.line), 0);
    }
    if (!joints.length) fail(t.line, 'MOTION before any ROOT');
    if (!nch) fail(t.line, 'the hierarchy has no channels');

    t = lx.next();
    if (!t || t.s !== 'Frames:') fail(lx.line, "expected 'Frames:' after MOTION");
    let v = lx.onLine();
    const frames = v ? num(v.s) : NaN;
    if (!Number.isInteger(frames) || frames < 1 || frames > 1e7) fail(t.line, "'Frames:' needs a positive integer");
    t = lx.next();
    if (!t || t.s !== 'Frame') fail(lx.line, "expected 'Frame Time:'");
    v = lx.onLine();
    if (!v || v.s !== 'Time:') fail(t.line, "expected 'Frame Time:'");
    v = lx.onLine();
    const frameTime = v ? num(v.s) : NaN;
    if (!(frameTime > 0)) fail(t.line, "'Frame Time:' needs a positive number");
    v = lx.onLine();
    if (v) fail(v.line, `unexpected '${quote(v.s)}' after Frame Time`);
    const out = { joints, channels: nch, frames, frameTime, data: null };
    if (opts.motion === false) return out;

    const data = new Float64Array(frames * nch);
    lx.endLine();
    for (let f = 0; f < frames; f++) {
        /* The next non-blank line. */
        let first = lx.next();
        if (!first) fail(lx.line, `the file ends after ${f} of ${frames} frames (truncated?)`);
        const line = first.line;
        let k = 0;
        for (let tk = first; tk; tk = lx.onLine()) {
            if (k < nch) {
                const x = num(tk.s);
                if (!Number.isFinite(x)) fail(line, `frame ${f}, channel ${k + 1}: '${quote(tk.s)}' is not a number`);
                data[f * nch + k] = x;
            }
            k++;
        }
        if (k < nch && lx.li + 1 >= lx.lines.length)
            fail(line, `the file ends inside frame ${f} (${k} of ${nch} values; truncated?)`);
        if (k !== nch) fail(line, `frame ${f} has ${k} values, the hierarchy has ${nch} channels`);
        first = null;
    }
    const extra = lx.next();
    if (extra) fail(extra.line, `data after the last of the ${frames} frames given by 'Frames:'`);
    out.data = data;
    return out;
}

/* ---------------------------------------------------------------- kinematics */

function matMul(a, b) {
    const r = new Array(9);
    for (let i = 0; i < 3; i++)
        for (let j = 0; j < 3; j++)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    return r;
}

function axisRot(axis, deg) {
    const c = Math.cos((deg * Math.PI) / 180), s = Math.sin((deg * Math.PI) / 180);
    const m = [0, 0, 0, 0, 0, 0, 0, 0, 0];
    const i = (axis + 1) % 3, j = (axis + 2) % 3;
    m[4 * axis] = 1;
    m[3 * i + i] = c;
    m[3 * i + j] = -s;
    m[3 * j + i] = s;
    m[3 * j + j] = c;
    return m;
}

/*
 * World pose at `frame`: {pos: [[x, y, z] per joint], rot: [row-major 3x3 per joint]}.
 */
export function bvhPose(bvh, frame) {
    const row = frame * bvh.channels;
    const pos = [], rot = [];
    bvh.joints.forEach((j, i) => {
        const t = [...j.offset];
        let r = [1, 0, 0, 0, 1, 0, 0, 0, 1];
        j.channels.forEach((c, k) => {
            const v = bvh.data[row + j.first + k];
            if (c < 3) t[c] += v;
            else r = matMul(r, axisRot(c - 3, v));
        });
        if (j.parent < 0) {
            pos[i] = t;
            rot[i] = r;
        } else {
            const pr = rot[j.parent], pp = pos[j.parent];
            pos[i] = [0, 1, 2].map((a) => pp[a] + pr[3 * a] * t[0] + pr[3 * a + 1] * t[1] + pr[3 * a + 2] * t[2]);
            rot[i] = matMul(pr, r);
        }
    });
    return { pos, rot };
}

/* ---------------------------------------------------------------- chains */

export function jointIndex(bvh, name) {
    return bvh.joints.findIndex((j) => j.name === name);
}

/* Whether joint `b` descends from joint `a` (indices; not equal). */
export function descends(bvh, a, b) {
    for (let p = bvh.joints[b].parent; p >= 0; p = bvh.joints[p].parent) if (p === a) return true;
    return false;
}

/* The joints from `from` down to `to` (names), or null when `to` does not descend from it. */
export function chainBetween(bvh, from, to) {
    const a = jointIndex(bvh, from), b = jointIndex(bvh, to);
    if (a < 0 || b < 0 || !descends(bvh, a, b)) return null;
    const path = [];
    for (let p = b; p !== a; p = bvh.joints[p].parent) path.push(bvh.joints[p].name);
    path.push(from);
    return path.reverse();
}

/* What is wrong with chain `names` (at least 2 joints, each descending from the one
 * before), or null when it is usable. */
export function chainProblem(bvh, names) {
    if (names.length < 2) return 'choose at least two joints';
    if (names.length > 17) return 'a chain has at most 17 joints';
    for (let i = 0; i < names.length; i++) {
        if (jointIndex(bvh, names[i]) < 0) return `no joint named '${names[i]}'`;
        if (i > 0 && !descends(bvh, jointIndex(bvh, names[i - 1]), jointIndex(bvh, names[i])))
            return `'${names[i]}' does not descend from '${names[i - 1]}'`;
    }
    return null;
}

/* ---------------------------------------------------------------- body frame and planes */

const dot3 = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross3 = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
function norm3(v) {
    const n = Math.sqrt(dot3(v, v));
    return n > 1e-12 ? v.map((x) => x / n) : null;
}

/*
 * Body coordinates (forward, lateral, up) of the chain's joints at `frame`: relative to
 * the hierarchy root above the chain, the heading (the yaw of the root's local +X) removed.
 */
export function bodyPoints(bvh, chain, frame) {
    const idx = chain.map((n) => jointIndex(bvh, n));
    let root = idx[0];
    while (bvh.joints[root].parent >= 0) root = bvh.joints[root].parent;
    const { pos, rot } = bvhPose(bvh, frame);
    const rr = rot[root];
    const up = [0, 1, 0];
    let lat = norm3([rr[0], 0, rr[6]]);
    if (!lat) {
        const fwd0 = norm3([rr[2], 0, rr[8]]) || [0, 0, 1];
        lat = cross3(up, fwd0);
    }
    const fwd = cross3(lat, up);
    const r0 = pos[root];
    return idx.map((i) => {
        const d = [pos[i][0] - r0[0], pos[i][1] - r0[1], pos[i][2] - r0[2]];
        return [dot3(d, fwd), dot3(d, lat), dot3(d, up)];
    });
}

const NAMED = {
    sagittal: [[1, 0, 0], [0, 0, 1]],
    frontal: [[0, 1, 0], [0, 0, 1]],
    transverse: [[1, 0, 0], [0, 1, 0]],
};

/* Eigen decomposition of a symmetric 3x3 (row-major) by Jacobi rotations: the
 * eigenvector of the smallest eigenvalue and the values. */
function smallestEigen(m) {
    const a = [...m];
    const v = [1, 0, 0, 0, 1, 0, 0, 0, 1];
    for (let sweep = 0; sweep < 50; sweep++) {
        const off = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
        if (off < 1e-30) break;
        for (const [p, q] of [[0, 1], [0, 2], [1, 2]]) {
            const apq = a[3 * p + q];
            if (Math.abs(apq) < 1e-300) continue;
            const theta = (a[3 * q + q] - a[3 * p + p]) / (2 * apq);
            const t = Math.sign(theta || 1) / (Math.abs(theta) + Math.sqrt(theta * theta + 1));
            const c = 1 / Math.sqrt(t * t + 1), s = t * c;
            for (let k = 0; k < 3; k++) { /* a = J^T a J */
                const akp = a[3 * k + p], akq = a[3 * k + q];
                a[3 * k + p] = c * akp - s * akq;
                a[3 * k + q] = s * akp + c * akq;
            }
            for (let k = 0; k < 3; k++) {
                const apk = a[3 * p + k], aqk = a[3 * q + k];
                a[3 * p + k] = c * apk - s * aqk;
                a[3 * q + k] = s * apk + c * aqk;
            }
            for (let k = 0; k < 3; k++) {
                const vkp = v[3 * k + p], vkq = v[3 * k + q];
                v[3 * k + p] = c * vkp - s * vkq;
                v[3 * k + q] = s * vkp + c * vkq;
            }
        }
    }
    const vals = [a[0], a[4], a[8]];
    const i = vals.indexOf(Math.min(...vals));
    return { vector: [v[i], v[3 + i], v[6 + i]], values: vals, index: i };
}

/*
 * The plane's axes in body coordinates, {x, y, normal, outOfPlane}: a named plane, or
 * 'auto', the best fit of the chain's unit segment directions over `frames` (indices),
 * oriented like the nearest named plane whose x axis, projected, becomes its x axis.
 */
export function planeAxes(bvh, chain, plane, frames) {
    const body = frames.map((f) => bodyPoints(bvh, chain, f));
    let x, y, n;
    if (plane !== 'auto') {
        [x, y] = NAMED[plane];
        n = cross3(x, y);
    } else {
        const m = [0, 0, 0, 0, 0, 0, 0, 0, 0];
        for (const pts of body)
            for (let i = 0; i + 1 < pts.length; i++) {
                const u = norm3([0, 1, 2].map((k) => pts[i + 1][k] - pts[i][k]));
                if (!u) continue;
                for (let r = 0; r < 3; r++) for (let c = 0; c < 3; c++) m[3 * r + c] += u[r] * u[c];
            }
        n = smallestEigen(m).vector;
        let best = -1, near = 'sagittal';
        for (const name of Object.keys(NAMED)) {
            const d = Math.abs(dot3(n, cross3(...NAMED[name])));
            if (d > best) { best = d; near = name; }
        }
        const [nx, ny] = NAMED[near];
        if (dot3(n, cross3(nx, ny)) < 0) n = n.map((c) => -c);
        let d = dot3(nx, n);
        x = norm3(nx.map((c, k) => c - d * n[k]));
        if (!x) {
            d = dot3(ny, n);
            x = norm3(ny.map((c, k) => c - d * n[k]));
        }
        y = cross3(n, x);
    }
    let num = 0, den = 0;
    for (const pts of body)
        for (let i = 0; i + 1 < pts.length; i++) {
            const u = norm3([0, 1, 2].map((k) => pts[i + 1][k] - pts[i][k]));
            if (!u) continue;
            num += dot3(u, n) ** 2;
            den++;
        }
    return { x, y, normal: n, outOfPlane: den ? num / den : 0, body };
}

/*
 * The chain projected onto `plane` at every frame of `frames`: {frames: [[[u, v] per
 * joint] per frame], axes}. The frames default to all.
 */
export function projectChain(bvh, chain, plane = 'auto', frames = null) {
    const fs = frames || Array.from({ length: bvh.frames }, (_, i) => i);
    const ax = planeAxes(bvh, chain, plane, fs);
    return {
        frames: ax.body.map((pts) => pts.map((p) => [dot3(p, ax.x), dot3(p, ax.y)])),
        axes: { x: ax.x, y: ax.y, normal: ax.normal, outOfPlane: ax.outOfPlane },
    };
}
