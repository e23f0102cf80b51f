/*
 * The BVH reader of the "new design" flow (model/bvh.js): a small file with known forward
 * kinematics, chains, errors with their line numbers as the service reports them, and
 * against the service's importer (build/linkage import-bvh) on the shared motion files:
 * the same joints, the same projected bone angles and lengths, the same fitted plane.
 * A missing build/linkage or ../shared fails the comparisons with the reason.
 */
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { parseBvh, bvhPose, chainBetween, chainProblem, projectChain, planeAxes, BvhError }
    from '../model/bvh.js';
import { drawBvhPreview } from '../draw/bvh.js';
import { near, webDir } from './helpers.js';

const root = path.resolve(webDir, '..');
const linkage = path.resolve(root, process.env.BUILD || 'build', 'linkage');
const shared = path.resolve(root, process.env.LK_SHARED || '../shared', 'data/bvh');

/* Root at the origin with a Z rotation; an upper arm of 10 along +X; a forearm of 5. */
const SMALL = `HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Arm
\t{
\t\tOFFSET 1 2 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tJOINT Fore
\t\t{
\t\t\tOFFSET 10 0 0
\t\t\tCHANNELS 1 Zrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 5 0 0
\t\t\t}
\t\t}
\t}
}
MOTION
Frames: 3
Frame Time: 0.1
0 0 0 0 0 0 0 0 0 0
1 2 3 90 0 0 0 0 0 0
0 0 0 0 0 0 90 0 0 -90
`;

test('the hierarchy, channels and frames of a small file', () => {
    const b = parseBvh(SMALL);
    assert.deepEqual(b.joints.map((j) => j.name), ['Hips', 'Arm', 'Fore', 'Fore:end']);
    assert.deepEqual(b.joints.map((j) => j.parent), [-1, 0, 1, 2]);
    assert.deepEqual(b.joints.map((j) => j.depth), [0, 1, 2, 3]);
    assert.equal(b.joints[3].endSite, true);
    assert.equal(b.channels, 10);
    assert.equal(b.frames, 3);
    near(b.frameTime, 0.1, 0);
    assert.deepEqual(b.joints.map((j) => j.first), [0, 6, 9, 0]);
    assert.equal(b.data.length, 30);
    /* Hierarchy only: no data. */
    const h = parseBvh(SMALL, { motion: false });
    assert.equal(h.data, null);
    assert.equal(h.joints.length, 4);
});

test('forward kinematics composes offsets, positions and rotations in channel order', () => {
    const b = parseBvh(SMALL);
    let p = bvhPose(b, 0).pos;
    assert.deepEqual(p[3], [16, 2, 0]);
    /* Frame 1: the root moves by (1,2,3) and turns 90 degrees about Z. */
    p = bvhPose(b, 1).pos;
    near(p[1][0], 1 - 2, 1e-12);
    near(p[1][1], 2 + 1, 1e-12);
    near(p[3][0], -1, 1e-12);
    near(p[3][1], 3 + 15, 1e-12);
    near(p[3][2], 3, 1e-12);
    /* Frame 2: the arm turns +90 about Z, the forearm -90: the end points along +X again. */
    p = bvhPose(b, 2).pos;
    near(p[2][0], 1, 1e-12);
    near(p[2][1], 12, 1e-12);
    near(p[3][0], 6, 1e-12);
    near(p[3][1], 12, 1e-12);
});

test('chains between joints and what is wrong with a chain', () => {
    const b = parseBvh(SMALL);
    assert.deepEqual(chainBetween(b, 'Hips', 'Fore:end'), ['Hips', 'Arm', 'Fore', 'Fore:end']);
    assert.deepEqual(chainBetween(b, 'Arm', 'Fore'), ['Arm', 'Fore']);
    assert.equal(chainBetween(b, 'Fore', 'Arm'), null);
    assert.equal(chainProblem(b, ['Arm', 'Fore:end']), null);
    assert.match(chainProblem(b, ['Arm']), /at least two/);
    assert.match(chainProblem(b, ['Fore', 'Arm']), /'Arm' does not descend from 'Fore'/);
    assert.match(chainProblem(b, ['Arm', 'Nope']), /no joint named 'Nope'/);
});

test('projection onto the named planes in the body frame', () => {
    const b = parseBvh(SMALL);
    /* Frame 0: root X is the lateral axis, Y up, forward = lateral x up = -Z. */
    const s = projectChain(b, ['Arm', 'Fore', 'Fore:end'], 'frontal', [0]);
    assert.deepEqual(s.frames[0], [[1, 2], [11, 2], [16, 2]]);
    const t = projectChain(b, ['Arm', 'Fore'], 'transverse', [0]);
    near(t.frames[0][1][1], 11, 1e-12); /* lateral */
    /* The heading is removed: frame 1's 90-degree yaw about Z is a roll here, not a yaw;
       still the chain keeps its length in the frontal plane. */
    const f = projectChain(b, ['Arm', 'Fore:end'], 'frontal', [1]);
    near(Math.hypot(f.frames[0][1][0] - f.frames[0][0][0], f.frames[0][1][1] - f.frames[0][0][1]), 15, 1e-9);
});

function throwsLine(text, line, re) {
    assert.throws(() => parseBvh(text), (e) => {
        assert.ok(e instanceof BvhError, `a BvhError: ${e}`);
        assert.equal(e.line, line, e.message);
        assert.match(e.message, re);
        return true;
    });
}

test('malformed files are reported with their line, as the service words it', () => {
    const lines = SMALL.split('\n');
    const edit = (i, s) => lines.map((l, k) => (k === i ? s : l)).join('\n');
    throwsLine(edit(4, '\tCHANNELS 5 Xposition Yposition Zposition Zrotation Xrotation Yrotation'), 5,
        /CHANNELS 5 lists 6 channel names/);
    throwsLine(edit(23, '0 x1y 0 0 0 0 0 0 0 0'), 24, /frame 0, channel 2: 'x1y' is not a number/);
    throwsLine(edit(23, '0 0 0 0 0 0 0 0 0 0 1.5'), 24, /frame 0 has 11 values, the hierarchy has 10 channels/);
    throwsLine(edit(5, '\tJOINTX Arm'), 6, /unexpected 'JOINTX' in the hierarchy/);
    throwsLine(SMALL.slice(0, SMALL.indexOf('0 0 0 0 0 0 90')), 26, /the file ends after 2 of 3 frames/);
    throwsLine(SMALL.slice(0, SMALL.lastIndexOf(' 0 -90')), 26, /the file ends inside frame 2 \(8 of 10 values; truncated\?\)/);
    throwsLine('', 1, /the file is empty/);
    throwsLine('HIERARCHY\nROOT A\n{\nOFFSET 0 0\n', 4, /OFFSET needs 3 numbers, got 2/);
});

test('the preview draws the chain, its ghosts and the end path', () => {
    const b = parseBvh(SMALL);
    const pr = projectChain(b, ['Arm', 'Fore', 'Fore:end'], 'frontal');
    const calls = { lines: 0, arcs: 0 };
    const ctx = { save() {}, restore() {}, fillRect() {}, beginPath() {}, moveTo() {}, lineTo() { calls.lines++; },
        stroke() {}, fill() {}, arc() { calls.arcs++; } };
    const m = drawBvhPreview(ctx, 300, 200, pr.frames);
    assert.ok(m && m.scale > 0);
    assert.equal(calls.arcs, 3, 'one dot per joint');
    assert.ok(calls.lines >= 4);
    assert.equal(drawBvhPreview(ctx, 300, 200, []), null);
});

/* What the comparisons need: fail, naming it, when it is not there. */
function needTools() {
    assert.ok(fs.existsSync(linkage), `${linkage} is missing (build it with make)`);
    assert.ok(fs.existsSync(shared), `${shared} is missing (set LK_SHARED to the shared folder)`);
}
const CASES = [
    ['cmu_13_26_wave_trimmed.bvh', ['RightArm', 'RightForeArm', 'RightHand'], 133, 204],
    ['jumping_jacks.bvh', ['LeftShoulder', 'LeftElbow', 'LeftWrist'], 57, 88],
    ['cmu_07_01_walk.bvh', ['CC_Base_L_Thigh', 'CC_Base_L_Calf', 'CC_Base_L_Foot', 'CC_Base_L_ToeBase'], 1, 65],
];

for (const [file, chain, a, bFrame] of CASES) {
    test(`${file}: the same angles, lengths and plane as the service's importer`, () => {
            needTools();
            const text = fs.readFileSync(path.join(shared, file), 'utf8');
            const bvh = parseBvh(text);
            const tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'lk-bvh-'));
            try {
                for (const plane of ['sagittal', 'frontal', 'auto']) {
                    const out = path.join(tmp, `${plane}.json`);
                    const sum = JSON.parse(execFileSync(linkage, ['import-bvh', path.join(shared, file),
                        '--chain', chain.join(','), '--plane', plane, '--frames', `${a}:${bFrame}`,
                        '--samples', String(bFrame - a + 1), '-o', out], { encoding: 'utf8' }));
                    const doc = JSON.parse(fs.readFileSync(out, 'utf8'));
                    assert.equal(sum.frames, bvh.frames);
                    assert.equal(sum.joints, bvh.joints.length);
                    assert.equal(sum.channels, bvh.channels);
                    const frames = Array.from({ length: bFrame - a + 1 }, (_, i) => a + i);
                    const ax = planeAxes(bvh, chain, plane, frames);
                    for (const [k, v] of [['x', 0], ['y', 1], ['normal', 2]])
                        for (let c = 0; c < 3; c++) near(ax[k][c], sum.axes[v][c], 1e-6, `${plane} ${k}[${c}]`);
                    const pr = projectChain(bvh, chain, plane, frames);
                    /* Bone i starts at chain joint i: its angle at t = 0 is frame a's. */
                    for (let i = 0; i + 1 < chain.length; i++) {
                        const comp = doc.components.find((c) => c.id === chain[i]);
                        const p = pr.frames[0][i], q = pr.frames[0][i + 1];
                        const ang = Math.atan2(q[1] - p[1], q[0] - p[0]);
                        const d = Math.atan2(Math.sin(comp.state[0] - ang), Math.cos(comp.state[0] - ang));
                        near(d, 0, 1e-6, `${plane} ${chain[i]} angle`);
                        const len = pr.frames.reduce((s, f) => s + Math.hypot(f[i + 1][0] - f[i][0], f[i + 1][1] - f[i][1]), 0) / frames.length;
                        near(comp.segment[1][0], len, 1e-6 * len, `${plane} ${chain[i]} length`);
                    }
                }
            } finally {
                fs.rmSync(tmp, { recursive: true, force: true });
            }
        });
}

test('every shared file parses, hierarchy only and in full', () => {
    needTools();
    for (const f of fs.readdirSync(shared).filter((x) => x.endsWith('.bvh'))) {
        const text = fs.readFileSync(path.join(shared, f), 'utf8');
        const h = parseBvh(text, { motion: false });
        const b = parseBvh(text);
        assert.equal(h.joints.length, b.joints.length);
        assert.equal(b.data.length, b.frames * b.channels, f);
    }
});
