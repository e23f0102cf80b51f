/*
 * The front end in a real browser against a real service: build/linkaged on a loopback
 * port with a temporary database, Debian's Chromium driven by playwright-core. One
 * designer's session from sign-up to export, in stages that each leave a screenshot in
 * tests/out/web/: sign up, team and project, upload satyr-leg, replace every motor by
 * clicks on the canvas and the gallery (once through a chosen pair of components),
 * undo and redo, a conflicting change by a team mate, an optimization watched to its
 * end, an auxiliary link, export, the jobs page, shaped links and depth layers, a design from a BVH
 * file, and lanternino's animation frame rate. It prints the time
 * from a motor click to the candidates drawn and the frame rate, and fails on any
 * browser console error that the test did not provoke on purpose.
 *
 * Nothing here skips: a missing build/linkaged, Chromium or playwright-core fails the first
 * test with the reason, and a stage after a failed one fails as "not run". The first test
 * also checks that every route this file and web/api.js use is in the service's route
 * table (GET /api/openapi.json), so that no stage can meet a 404 or a 501 by design.
 */
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { webDir } from './helpers.js';

const root = path.resolve(webDir, '..');
const build = process.env.BUILD || 'build';
const daemonPath = path.resolve(root, build, 'linkaged');
const chromiumPath = process.env.CHROMIUM || '/usr/bin/chromium';
const outDir = path.resolve(root, 'tests/out/web');
const CHROMIUM_ARGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-background-networking',
    '--disable-component-update', '--disable-sync', '--no-first-run'];

/* What the tests need and do not have, as a sentence; null when all is there. */
let missing = null;
if (!fs.existsSync(daemonPath)) missing = `${path.relative(root, daemonPath)} is missing (build it with make)`;
else if (!fs.existsSync(chromiumPath)) missing = `${chromiumPath} is missing (apt-get install -y chromium)`;
let chromium = null;
if (!missing) {
    try {
        ({ chromium } = await import('playwright-core'));
    } catch {
        missing = 'playwright-core is not installed (npm ci in web/)';
    }
}

const state = {
    daemon: null, base: null, tmp: null, ctx: null, page: null, errors: [], allowed: [],
    email: `designer-${process.pid}-${Date.now()}@example.org`, password: 'correct horse 42',
    token: null, designId: null, clicks: [], fps: null, failedStage: null, setupError: null,
};

/* Run `fn` only if no earlier stage failed (later stages build on earlier ones); a stage
   that cannot run fails, naming the stage it needed. */
function stage(name, fn, timeout = 60000) {
    test(name, { timeout }, async (t) => {
        if (state.failedStage)
            throw new Error(`not run: needs "${state.failedStage}", which failed`);
        try {
            await fn(t);
        } catch (e) {
            state.failedStage = name;
            await shot(`failed-${name.replace(/[^a-z0-9]+/gi, '-').toLowerCase()}`).catch(() => {});
            throw e;
        }
    });
}

async function shot(name) {
    if (!state.page) return;
    await state.page.screenshot({ path: path.join(outDir, `${name}.png`) });
}

function startDaemon() {
    return new Promise((resolve, reject) => {
        const db = path.join(state.tmp, 'linkage.db');
        const p = spawn(daemonPath, ['--port', '0', '--db', db, '--web', webDir,
            '--migrations', path.join(root, 'migrations'), '--log-level', 'warn'],
        { cwd: root, stdio: ['ignore', 'pipe', 'pipe'] });
        let out = '';
        const timer = setTimeout(() => reject(new Error(`linkaged did not start: ${out}`)), 15000);
        p.stdout.on('data', (d) => {
            out += d;
            const m = /listening on (http:\/\/[^\s]+)/.exec(out);
            if (m) {
                clearTimeout(timer);
                resolve({ proc: p, base: m[1].replace(/\/$/, '') });
            }
        });
        p.stderr.on('data', (d) => {
            if (process.env.LK_WEB_DEBUG) process.stderr.write(d);
        });
        p.on('exit', (code) => reject(new Error(`linkaged exited (${code}): ${out}`)));
    });
}

/* A request of a team mate's script, outside the browser (bearer token). */
async function http(method, p, body) {
    const res = await fetch(state.base + p, {
        method,
        headers: { 'Content-Type': 'application/json', Authorization: `Bearer ${state.token}` },
        body: body === undefined ? undefined : JSON.stringify(body),
    });
    const text = await res.text();
    return { status: res.status, json: text ? JSON.parse(text) : null };
}

const editor = (fn, arg) => state.page.evaluate(fn, arg);
/* Pixels of the canvas `sel` whose channels (r, g, b, a) all lie within [lo, hi]. */
const countPixels = (sel, lo, hi) => editor(([s, l, h]) => {
    const c = document.querySelector(s);
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4)
        n += [0, 1, 2, 3].every((k) => d[i + k] >= l[k] && d[i + k] <= h[k]);
    return n;
}, [sel, lo, hi]);
/* The bounds of countPixels() for a colour [r, g, b] within +-tol, any alpha. */
const around = (rgb, tol) => [[...rgb.map((v) => v - tol), 0], [...rgb.map((v) => v + tol), 255]];
const design = () => editor(() => {
    const e = window.linkageStudio.editor;
    return e && e.design ? { version: e.design.version, step: e.design.step,
        motors: e.design.motors_remaining, busy: e.busy } : null;
});

before(async () => {
    if (missing) return;
    try {
        await setUp();
    } catch (e) {
        state.setupError = e;
    }
});

async function setUp() {
    fs.mkdirSync(outDir, { recursive: true });
    for (const f of fs.readdirSync(outDir)) if (f.endsWith('.png')) fs.rmSync(path.join(outDir, f));
    state.tmp = fs.mkdtempSync(path.join(os.tmpdir(), 'lk-web-'));
    const d = await startDaemon();
    state.daemon = d.proc;
    state.base = d.base;
    const profile = fs.mkdtempSync(path.join(state.tmp, 'chromium-'));
    state.ctx = await chromium.launchPersistentContext(profile, {
        executablePath: chromiumPath, headless: true, args: CHROMIUM_ARGS,
        viewport: { width: 1280, height: 800 }, deviceScaleFactor: 1, acceptDownloads: true,
    });
    state.page = state.ctx.pages()[0] || await state.ctx.newPage();
    state.page.on('console', (m) => {
        if (m.type() !== 'error') return;
        const text = m.text();
        const i = state.allowed.findIndex((a) => a.test(text));
        if (i >= 0) state.allowed.splice(i, 1);
        else state.errors.push(text);
    });
    state.page.on('pageerror', (e) => state.errors.push(`uncaught: ${e.message}`));
    state.page.setDefaultTimeout(15000);
}

after(async () => {
    if (state.ctx) await state.ctx.close().catch(() => {});
    if (state.daemon) {
        state.daemon.removeAllListeners('exit');
        state.daemon.kill('SIGTERM');
        await new Promise((r) => setTimeout(r, 300));
    }
    if (state.tmp) fs.rmSync(state.tmp, { recursive: true, force: true });
    if (state.clicks.length) {
        const all = state.clicks.map((c) => c.drawn);
        console.log(`# click to candidates drawn (satyr-leg, ms): ${state.clicks.map((c) => `${c.motor}${c.pair ? ' (pair)' : ''} ${c.drawn.toFixed(0)} [service ${c.service.toFixed(0)}, wall ${c.wall.toFixed(0)}]`).join('; ')}; worst ${Math.max(...all).toFixed(0)}`);
    }
    if (state.fps) console.log(`# lanternino animation: ${state.fps.fps.toFixed(1)} fps over ${state.fps.seconds.toFixed(1)} s, ${state.fps.drawMsPerFrame.toFixed(2)} ms drawing per frame, longest gap ${state.fps.maxGapMs.toFixed(0)} ms`);
});

/* The routes web/api.js calls, as [METHOD, path with {} for each parameter]. */
function apiRoutes() {
    const src = fs.readFileSync(path.join(webDir, 'api.js'), 'utf8');
    const verbs = { get: 'GET', post: 'POST', patch: 'PATCH', del: 'DELETE' };
    const routes = [];
    const re = /(?:\b(get|post|patch|del)\(|request\('([A-Z]+)',\s*|new EventSource\()`\$\{BASE\}([^`?$]*(?:\$\{[^}]*\}[^`?$]*)*)/g;
    for (const m of src.matchAll(re)) {
        const method = m[1] ? verbs[m[1]] : m[2] || 'GET';
        /* A ${...} after a slash is a path parameter; one elsewhere adds a query string. */
        const p = m[3].replace(/\/\$\{[^}]*\}/g, '/{}').replace(/\$\{.*$/, '');
        routes.push([method, `/api/v1${p}`]);
    }
    return routes;
}

/* The routes this file calls itself, outside the page. */
const TEST_ROUTES = [
    ['POST', '/api/v1/sessions'], ['POST', '/api/v1/users'], ['GET', '/api/v1/jobs'],
    ['GET', '/api/v1/designs/{}'], ['GET', '/api/v1/designs/{}/steps'],
    ['POST', '/api/v1/designs/{}/checkout'], ['POST', '/api/v1/projects/{}/designs'],
    ['POST', '/api/v1/designs/{}/shape'], ['POST', '/api/v1/projects/{}/designs/bvh'],
];

stage('the daemon, Chromium and playwright-core are there, and every route used is served', async () => {
    assert.equal(missing, null, `cannot run the browser tests: ${missing}`);
    if (state.setupError) throw new Error(`setting up the daemon and Chromium failed: ${state.setupError.stack}`);
    const r = await fetch(`${state.base}/api/openapi.json`);
    assert.equal(r.status, 200);
    const served = new Set();
    for (const [p, ops] of Object.entries((await r.json()).paths))
        for (const m of Object.keys(ops)) served.add(`${m.toUpperCase()} ${p.replace(/\{[^}]*\}/g, '{}')}`);
    const used = [...apiRoutes(), ...TEST_ROUTES].map(([m, p]) => `${m} ${p}`);
    assert.ok(apiRoutes().length >= 30, `web/api.js routes found: ${apiRoutes().length}`);
    const absent = [...new Set(used)].filter((u) => !served.has(u));
    assert.deepEqual(absent, [], 'routes used by the page or the test that the service does not serve');
});

stage('sign up and land on the teams page', async () => {
    const p = state.page;
    await p.goto(`${state.base}/`);
    await p.waitForSelector('form.auth-card');
    await shot('01-sign-in');
    await p.click('text=Create one');
    await p.fill('input[name=name]', 'Ada Designer');
    await p.fill('input[name=email]', state.email);
    await p.fill('input[name=password]', state.password);
    await p.click('button[type=submit]');
    await p.waitForSelector('input[name=team-name]');
    assert.equal(await p.textContent('.user-name'), 'Ada Designer');
    /* The test's own bearer token for a team mate's changes later. */
    const r = await fetch(`${state.base}/api/v1/sessions`, { method: 'POST', headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify({ email: state.email, password: state.password }) });
    state.token = (await r.json()).token;
    assert.ok(state.token);
    await shot('02-teams');
});

stage('create a team, add a member, create a project', async () => {
    const p = state.page;
    await p.fill('input[name=team-name]', 'Creature Lab');
    await p.click('text=Create team');
    await p.waitForSelector('input[name=project-name]');
    /* A second designer joins as viewer. */
    const mate = `mate-${Date.now()}@example.org`;
    await fetch(`${state.base}/api/v1/users`, { method: 'POST', headers: { 'Content-Type': 'application/json' },
        body: JSON.stringify({ email: mate, password: 'another pass 7', name: 'Bo Mate' }) });
    await p.fill('input[name=member-email]', mate);
    await p.selectOption('select[name=member-role]', 'viewer');
    await p.click('text=Add member');
    await p.waitForSelector('text=Bo Mate');
    await p.fill('input[name=project-name]', 'Satyr');
    await p.click('text=Create project');
    await p.waitForSelector('input[name=character-file]');
    await shot('03-project');
});

stage('upload satyr-leg and open the editor', async () => {
    const p = state.page;
    await p.setInputFiles('input[name=character-file]', path.join(webDir, 'examples/satyr-leg.json'));
    await p.waitForSelector('text=3 joint motors to replace');
    await p.click('text=Create design');
    await p.waitForSelector('canvas.design-canvas');
    await p.waitForFunction(() => { const e = window.linkageStudio.editor; return e && e.motion && e.geometry; });
    const d = await design();
    assert.deepEqual(d.motors, ['thigh-joint', 'shin-joint', 'foot-joint']);
    state.designId = await editor(() => window.linkageStudio.editor.id);
    /* Three red motors and the driver on the canvas. */
    const motors = await editor(() => window.linkageStudio.editor.geometry.motors.map((m) => m.kind));
    assert.deepEqual(motors.sort(), ['driver', 'joint', 'joint', 'joint']);
    /* Red pixels where the motors are drawn. */
    const pt = await editor(() => window.linkageStudio.editor.screenPoint('motor', 'shin-joint'));
    const red = await editor(([x, y]) => {
        const c = document.querySelector('canvas.design-canvas');
        const r = c.getBoundingClientRect();
        const k = c.width / r.width;
        const px = c.getContext('2d').getImageData(Math.round((x - r.left) * k), Math.round((y - r.top) * k), 1, 1).data;
        return [px[0], px[1], px[2]];
    }, pt);
    assert.ok(red[0] > 180 && red[1] < 80 && red[2] < 80, `motor pixel is red: ${red}`);
    await shot('04-editor-satyr');
    /* Space plays, arrows step, the sigma plot jumps. */
    await p.click('canvas.design-canvas', { position: { x: 20, y: 20 } });
    await p.keyboard.press('Space');
    await p.waitForTimeout(400);
    assert.equal(await editor(() => window.linkageStudio.editor.playing), true);
    await p.keyboard.press('Space');
    const t0 = await editor(() => window.linkageStudio.editor.t);
    await p.keyboard.press('ArrowRight');
    const t1 = await editor(() => window.linkageStudio.editor.t);
    assert.equal(t1, Math.round(t0) + 1);
    const box = await p.locator('canvas.sigma-plot').boundingBox();
    await p.mouse.click(box.x + 44 + (box.width - 54) * 0.5, box.y + box.height / 2);
    const t2 = await editor(() => window.linkageStudio.editor.t);
    assert.ok(Math.abs(t2 - 50) <= 1, `sigma plot click jumps to the middle: ${t2}`);
    await p.keyboard.press('ArrowLeft');
    await shot('05-editor-scrubbed');
    /* Wheel zooms about the pointer, a drag pans, Fit brings it back. */
    const cbox = await p.locator('canvas.design-canvas').boundingBox();
    const v0 = await editor(() => ({ ...window.linkageStudio.editor.canvasCtl.view }));
    await p.mouse.move(cbox.x + 200, cbox.y + 150);
    await p.mouse.wheel(0, -300);
    await p.waitForFunction((s0) => window.linkageStudio.editor.canvasCtl.view.scale > s0 * 1.5, v0.scale);
    await p.mouse.move(cbox.x + 300, cbox.y + 300);
    await p.mouse.down();
    await p.mouse.move(cbox.x + 360, cbox.y + 280, { steps: 5 });
    await p.mouse.up();
    const v1 = await editor(() => ({ ...window.linkageStudio.editor.canvasCtl.view }));
    assert.ok(v1.scale > v0.scale * 1.5, 'zoomed in');
    await shot('05-editor-zoomed');
    await p.click('text=Fit');
    const v2 = await editor(() => ({ ...window.linkageStudio.editor.canvasCtl.view }));
    assert.ok(Math.abs(v2.scale - v0.scale) / v0.scale < 1e-9 && Math.abs(v2.ox - v0.ox) < 1e-6, 'Fit restores the fitted view');
});

async function clickMotorAndWait(motor, viaPair = null) {
    const p = state.page;
    const before = await editor(() => window.linkageStudio.timings.length);
    const wall0 = Date.now();
    if (viaPair) {
        for (const c of viaPair) {
            const pt = await editor((id) => window.linkageStudio.editor.screenPoint('component', id), c);
            await p.mouse.click(pt[0], pt[1]);
        }
    } else {
        const pt = await editor((id) => window.linkageStudio.editor.screenPoint('motor', id), motor);
        assert.ok(pt, `motor ${motor} on screen`);
        await p.mouse.click(pt[0], pt[1]);
    }
    await p.waitForFunction((n) => window.linkageStudio.timings.length > n, before);
    const wall = Date.now() - wall0;
    const rec = await editor(() => window.linkageStudio.timings[window.linkageStudio.timings.length - 1]);
    assert.equal(rec.motor, motor);
    assert.equal(rec.clicked, true);
    state.clicks.push({ motor, pair: !!viaPair, drawn: rec.toDrawn, service: rec.toResponse, wall });
    return rec;
}

stage('replace every motor through the canvas and the gallery', async () => {
    const p = state.page;
    let round = 0;
    for (;;) {
        const d = await design();
        if (!d.motors.length) break;
        round++;
        const motor = d.motors.includes('shin-joint') ? 'shin-joint' : d.motors[0];
        await clickMotorAndWait(motor);
        await p.waitForSelector('.candidate');
        /* Wait for the animated previews of the cards. */
        await p.waitForFunction(() => window.linkageStudio.editor.items.every((i) => i.view || i.failed || i.cand.valid === false));
        await shot(`06-candidates-${round}-${motor}`);
        let items = await editor(() => window.linkageStudio.editor.items.map((i) => ({ a: i.cand.a, b: i.cand.b, valid: i.cand.valid })));
        let pick = items.findIndex((i) => i.valid !== false);
        assert.ok(pick >= 0, `a valid candidate for ${motor}`);
        if (round === 2) {
            /* This time choose the pair on the canvas: the first candidate's components. */
            const pair = [items[pick].a, items[pick].b];
            await clickMotorAndWait(motor, pair);
            await p.waitForSelector('.candidate');
            items = await editor(() => window.linkageStudio.editor.items.map((i) => ({ a: i.cand.a, b: i.cand.b, valid: i.cand.valid })));
            assert.ok(items.every((i) => (i.a === pair[0] && i.b === pair[1]) || (i.a === pair[1] && i.b === pair[0])), 'pair search joins the chosen pair');
            pick = items.findIndex((i) => i.valid !== false);
            await p.waitForFunction(() => window.linkageStudio.editor.items.every((i) => i.view || i.failed || i.cand.valid === false));
            await shot(`06-candidates-${round}-${motor}-pair`);
        }
        const card = p.locator('.candidate').nth(pick);
        await card.hover();
        await p.waitForFunction(() => window.linkageStudio.editor.hoverCandidate !== null);
        await p.waitForTimeout(100);
        await shot(`07-overlay-${round}-${motor}`);
        const overlayPx = await countPixels('canvas.design-canvas', [171, 0, 171, 0], [255, 79, 255, 255]);
        assert.ok(overlayPx > 50, `the hovered candidate is overlaid in the candidate colour (${overlayPx} px)`);
        const v0 = d.version;
        await card.click();
        await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, v0);
        const d2 = await design();
        assert.equal(d2.motors.length, d.motors.length - 1);
        assert.ok(!d2.motors.includes(motor));
        await shot(`08-committed-${round}-${motor}`);
        assert.ok(round < 10, 'too many rounds');
    }
    assert.equal(round, 3);
    const steps = await p.locator('.steps .step').count();
    assert.equal(steps, 4);
    assert.match(await p.textContent('.motor-status'), /Every joint motor has been replaced/);
    /* The issue's budget: candidates drawn within 300 ms of the click. The service's search
       dominates and varies with the machine's load, so the median must hold it, and the
       front end's own share (answer to cards drawn) must stay small on every click. */
    const totals = state.clicks.filter((x) => !x.pair).map((c) => c.drawn).sort((a, b) => a - b);
    const median = totals[Math.floor(totals.length / 2)];
    assert.ok(median < 300, `median click to candidates drawn ${median.toFixed(0)} ms (limit 300)`);
    for (const c of state.clicks)
        assert.ok(c.drawn - c.service < 100, `the page drew ${c.motor}'s candidates ${(c.drawn - c.service).toFixed(0)} ms after the answer`);
});

stage('undo with Ctrl-Z and redo with the button', async () => {
    const p = state.page;
    const d0 = await design();
    await p.click('canvas.design-canvas', { position: { x: 10, y: 10 } });
    await p.keyboard.press('Control+z');
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, d0.version);
    const d1 = await design();
    assert.equal(d1.motors.length, 1);
    assert.equal(await p.locator('.step.current').count(), 1);
    await shot('09-undone');
    await p.click('text=Redo ↷');
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, d1.version);
    const d2 = await design();
    assert.equal(d2.step, d0.step);
    assert.equal(d2.motors.length, 0);
    /* Z alone undoes too, Shift-Z redoes. */
    await p.keyboard.press('z');
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy; }, d2.version);
    const d3 = await design();
    await p.keyboard.press('Shift+Z');
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, d3.version);
    assert.equal((await design()).step, d0.step);
    await shot('10-redone');
});

stage('branch from an older step in the history tree', async () => {
    const p = state.page;
    const end = await design();
    /* Go back to the first replacement and take another candidate for the next motor. */
    await p.click('.steps .step:has-text("Replaced shin-joint")');
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, end.version);
    const d = await design();
    assert.equal(d.motors.length, 2);
    const motor = d.motors[0];
    await clickMotorAndWait(motor);
    await p.waitForSelector('.candidate');
    const items = await editor(() => window.linkageStudio.editor.items.map((i) => i.cand.valid !== false));
    const pick = items.lastIndexOf(true);
    await p.locator('.candidate').nth(pick).click();
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, d.version);
    assert.equal((await design()).motors.length, 1);
    assert.ok(await p.locator('.step-glyph:text("↳")').count() >= 1, 'the tree shows a branch');
    await shot('11-branch');
    /* And back to the finished mechanism on the first branch. */
    const v = (await design()).version;
    await p.click(`.steps .step[data-step="${end.step}"]`);
    await p.waitForFunction((v0) => { const e = window.linkageStudio.editor; return e.design.version > v0 && !e.busy && e.motion; }, v);
    assert.equal((await design()).step, end.step);
});

stage('a team mate changes the design first: conflict, reload, nothing lost', async () => {
    const p = state.page;
    const d = await design();
    /* The team mate's script undoes one step behind the browser's back. */
    const steps = await http('GET', `/api/v1/designs/${state.designId}/steps`);
    const cur = steps.json.steps.find((s) => s.id === d.step);
    const r = await http('POST', `/api/v1/designs/${state.designId}/checkout`, { version: d.version, step: cur.parent });
    assert.equal(r.status, 200);
    /* Something typed in the optimize form must survive. */
    await p.fill('.opt-form input[name=evals]', '240');
    state.allowed.push(/status of 409/);
    await p.click('text=↶ Undo');
    await p.waitForSelector('.banner:not([hidden])');
    assert.match(await p.textContent('.banner'), /changed this design first/);
    await shot('12-conflict');
    await p.click('text=Reload the design');
    await p.waitForSelector('.banner', { state: 'hidden' });
    const d2 = await design();
    assert.equal(d2.version, r.json.design.version);
    assert.equal(d2.motors.length, 1);
    assert.equal(await p.inputValue('.opt-form input[name=evals]'), '240');
    /* Carry on: redo back to the finished mechanism. */
    await p.click('text=Redo ↷');
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, d2.version);
    assert.equal((await design()).motors.length, 0);
    assert.equal(state.allowed.length, 0, 'the 409 was seen in the console as expected');
});

stage('queue an optimization and watch its progress to the result', async () => {
    const p = state.page;
    await p.fill('.opt-form input[name=evals]', '1500');
    await p.fill('.opt-form input[name=seed]', '7');
    await p.click('text=Queue optimization');
    await p.waitForSelector('.job-line');
    await p.waitForFunction(() => /generation|Finished/.test(document.querySelector('.job-status').textContent), null, { timeout: 60000 });
    await shot('13-optimizing');
    await p.waitForFunction(() => /Finished|Failed|Cancelled/.test(document.querySelector('.job-line').textContent), null, { timeout: 170000 });
    const line = await p.textContent('.job-line');
    assert.match(line, /Finished/, `the job finished: ${line}`);
    const points = await editor(() => window.linkageStudio.editor.optimize.watch.points().length);
    assert.ok(points >= 2, `progress of several generations was seen live (${points})`);
    console.log(`# optimization: ${points} progress events seen`);
    /* The finished job's result is a new step; the design was still on the job's step, so
       the service made the result current, and the page follows. */
    await p.waitForFunction(() => /result is the current step|Open the result/.test(document.querySelector('.editor-side').textContent));
    await shot('14-optimized');
    if (await p.locator('text=Open the result').count()) {
        const d0 = await design();
        await p.click('text=Open the result');
        await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, d0.version);
    }
    await p.waitForFunction(() => document.querySelector('.step.current').textContent.includes('Optimized'));
    assert.ok(await p.locator('.steps .step').count() >= 6);
    await shot('14-result');
}, 240000);

stage('add an auxiliary link: pick two points, see the dyad, commit', async () => {
    const p = state.page;
    await p.click('text=Pick two points');
    for (const c of ['thigh', 'shin']) {
        const pt = await editor((id) => window.linkageStudio.editor.screenPoint('component', id), c);
        await p.mouse.click(pt[0], pt[1]);
    }
    await p.waitForFunction(() => { const a = window.linkageStudio.editor.aux; return a && a.plan; });
    await p.waitForTimeout(100);
    await shot('15-auxiliary-preview');
    const purple = await countPixels('canvas.design-canvas', ...around([0x7e, 0x22, 0xce], 11));
    assert.ok(purple > 30, `the dyad is drawn (${purple} px)`);
    const d0 = await design();
    await p.click('text=Add auxiliary link');
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, d0.version);
    const roles = await editor(() => window.linkageStudio.editor.model.components.map((c) => c.role));
    assert.ok(roles.filter((r) => r === 'auxiliary').length >= 2, `auxiliary links added: ${roles}`);
    assert.match(await p.textContent('.step.current'), /Auxiliary link/);
    await shot('15-auxiliary-added');
});

stage('export the current step as JSON', async () => {
    const p = state.page;
    const [dl] = await Promise.all([p.waitForEvent('download'), p.click('text=Export JSON')]);
    const file = await dl.path();
    const doc = JSON.parse(fs.readFileSync(file, 'utf8'));
    assert.equal(doc.format, 'linkage-assembly');
    assert.equal(doc.motors.filter((m) => m.angles).length, 0, 'the finished mechanism has no joint motors');
    assert.ok(doc.components.filter((c) => c.role === 'link').length >= 3);
    assert.match(dl.suggestedFilename(), /\.json$/);
    await shot('16-exported');
});

stage('export the parts as SVG and STL', async () => {
    const p = state.page;
    const [svg] = await Promise.all([p.waitForEvent('download'), p.click('button:text-is("SVG")')]);
    const text = fs.readFileSync(await svg.path(), 'utf8');
    assert.match(svg.suggestedFilename(), /\.svg$/);
    assert.match(text, /<svg[\s\S]*<circle/, 'the SVG has pin holes');
    const [stl] = await Promise.all([p.waitForEvent('download'), p.click('button:text-is("STL")')]);
    const bin = fs.readFileSync(await stl.path());
    const n = bin.readUInt32LE(80);
    assert.equal(bin.length, 84 + 50 * n, 'a binary STL');
    assert.ok(n > 100, `${n} triangles`);
});

stage('the jobs page lists the job', async () => {
    const p = state.page;
    await p.click('.app-nav >> text=Jobs');
    await p.waitForSelector('h1:has-text("Jobs")');
    const jobs = await http('GET', '/api/v1/jobs');
    assert.equal(jobs.status, 200);
    assert.ok(jobs.json.jobs.length >= 1, `the optimization's job is listed: ${JSON.stringify(jobs.json)}`);
    await p.waitForSelector('table.jobs tbody tr');
    await shot('17-jobs');
});

stage('shape the links with the tension slider: curves on the canvas, a new step', async () => {
    const p = state.page;
    await p.goto(`${state.base}/#/designs/${state.designId}`);
    await p.waitForFunction((id) => { const e = window.linkageStudio.editor; return e && String(e.id) === String(id) && e.motion && e.geometry; }, state.designId);
    const d0 = await design();
    await p.$eval('input[name=tension]', (el) => { el.value = '1.5'; el.dispatchEvent(new Event('input', { bubbles: true })); });
    assert.equal(await p.textContent('.tension-value'), '1.5');
    await p.click('button:text-is("Shape links")');
    await p.waitForFunction((v) => { const e = window.linkageStudio.editor; return e.design.version > v && !e.busy && e.motion; }, d0.version);
    const curves = await editor(() => window.linkageStudio.editor.geometry.components.filter((c) => c.kind === 'curve').map((c) => c.id));
    assert.ok(curves.length >= 5, `links drawn as curves: ${curves}`);
    assert.match(await p.textContent('.step.current'), /Shaped links \(tension 1\.5\)/);
    const sum = await editor(() => window.linkageStudio.editor.design.step_summary);
    assert.ok(sum.shape && sum.after.mean < sum.before.mean, `tangent change falls: ${JSON.stringify(sum)}`);
    console.log(`# shaped ${sum.links} links: tangent change ${sum.before.mean.toFixed(3)} -> ${sum.after.mean.toFixed(3)} rad on average`);
    /* The shapes are in the step's file, and the parts export follows them. */
    const doc = await editor(() => window.linkageStudio.editor.design.assembly);
    assert.ok(doc.components.filter((c) => c.shape && c.shape.tension === 1.5).length === curves.length);
    await shot('20-shaped');
});

stage('depth layers: colours per layer with a legend toggle', async () => {
    const p = state.page;
    const cur = await http('GET', `/api/v1/designs/${state.designId}`);
    const doc = JSON.parse(fs.readFileSync(path.join(webDir, 'test/fixtures/satyr-shaped.json'), 'utf8'));
    const r = await http('POST', `/api/v1/projects/${cur.json.design.project}/designs`, { name: 'Satyr layered', assembly: doc });
    assert.equal(r.status, 201);
    await p.goto(`${state.base}/#/designs/${r.json.design.id}`);
    await p.waitForFunction((id) => { const e = window.linkageStudio.editor; return e && String(e.id) === String(id) && e.motion && e.geometry; }, r.json.design.id);
    assert.ok(await p.isVisible('button.layer-toggle'), 'the layer toggle shows for a file with layers');
    assert.equal(await p.isVisible('.layer-legend'), false);
    const kinds = await editor(() => window.linkageStudio.editor.geometry.components.filter((c) => c.kind === 'curve').length);
    assert.equal(kinds, 7, 'the shaped links are curves');
    await p.click('button.layer-toggle');
    await p.waitForSelector('.layer-legend li');
    assert.deepEqual(await p.$$eval('.layer-legend li', (els) => els.map((e) => e.dataset.layer)), ['0', '1', '2', '3']);
    assert.equal(await p.getAttribute('button.layer-toggle', 'aria-pressed'), 'true');
    await p.waitForTimeout(100);
    /* Layer 3's colour (foot, link-2) is on the canvas. */
    const px = await countPixels('canvas.design-canvas', ...around([0xbe, 0x18, 0x5d], 9));
    assert.ok(px > 30, `layer 3 drawn in its colour (${px} px)`);
    await shot('21-layers');
    await p.keyboard.press('l');
    assert.equal(await p.getAttribute('button.layer-toggle', 'aria-pressed'), 'false');
    assert.equal(await p.isVisible('.layer-legend'), false);
});

stage('a new design from a BVH file: chain, frames, preview', async () => {
    const p = state.page;
    const bvhPath = path.resolve(root, process.env.LK_SHARED || '../shared', 'data/bvh/cmu_13_26_wave_trimmed.bvh');
    assert.ok(fs.existsSync(bvhPath), `${bvhPath} is missing (set LK_SHARED to the shared folder)`);
    const cur = await http('GET', `/api/v1/designs/${state.designId}`);
    const pid = cur.json.design.project;
    await p.goto(`${state.base}/#/projects/${pid}`);
    await p.waitForSelector('input[name=bvh-file]');
    await p.setInputFiles('input[name=bvh-file]', bvhPath);
    await p.waitForSelector('input[name=chain-joint]');
    assert.match(await p.textContent('.bvh-box'), /360 frames/);
    await p.selectOption('select[name=chain-from]', 'RightArm');
    await p.selectOption('select[name=chain-to]', 'RightHand');
    const chain = await p.$$eval('input[name=chain-joint]:checked', (els) => els.map((e) => e.value));
    assert.deepEqual(chain, ['RightArm', 'RightForeArm', 'RightHand']);
    await p.fill('input[name=frame-first]', '133');
    await p.fill('input[name=frame-last]', '204');
    await p.dispatchEvent('input[name=frame-last]', 'change');
    await p.waitForFunction(() => /frames 133–204/.test(document.querySelector('.bvh-box').textContent));
    const drawn = await countPixels('canvas.bvh-preview', ...around([0x25, 0x63, 0xeb], 11));
    assert.ok(drawn > 50, `the chain is drawn in the preview (${drawn} px)`);
    await p.locator('canvas.bvh-preview').scrollIntoViewIfNeeded();
    await shot('22-bvh-preview');
    await p.fill('input[name=design-name]', 'Wave from BVH');
    await p.click('text=Create design');
    await p.waitForFunction(() => { const e = window.linkageStudio.editor; return e && e.motion && e.geometry && e.model.name === 'Wave from BVH'; });
    const d = await design();
    assert.deepEqual(d.motors, ['RightArm-joint', 'RightForeArm-joint']);
    const sum = await editor(() => window.linkageStudio.editor.design.step_summary.bvh);
    assert.deepEqual(sum.cycle, [133, 204]);
    await shot('23-bvh-design');
});

stage('a multi-plane character in 3D: the Dragon orbits and animates', async () => {
    const p = state.page;
    await p.click('.app-nav >> text=3D');
    await p.waitForSelector('h1:has-text("Character in 3D")');
    await p.click('text=Open the Dragon example');
    await p.waitForFunction(() => /4 linkages, every one moves/.test(document.querySelector('.page p[aria-live]').textContent));
    const box = await p.locator('canvas.stage3d').boundingBox();
    await p.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
    await p.mouse.down();
    await p.mouse.move(box.x + box.width / 2 + 120, box.y + box.height / 2 + 40, { steps: 5 });
    await p.mouse.up();
    /* Something is drawn: non-background pixels in the links' colours. */
    const coloured = await countPixels('canvas.stage3d', [0, 0, 151, 1], [99, 255, 255, 255]);
    assert.ok(coloured > 200, `drawn link pixels: ${coloured}`);
    await shot('20-character-3d');
});

stage('lanternino animates smoothly', async () => {
    const p = state.page;
    await p.goto(`${state.base}/#/teams`);
    await p.click('.item-link >> text=Creature Lab');
    await p.click('.item-link >> text=Satyr');
    await p.selectOption('select[name=example]', 'lanternino.json');
    await p.waitForSelector('text=9 joint motors to replace');
    await p.click('text=Create design');
    await p.waitForFunction(() => { const e = window.linkageStudio.editor; return e && e.motion && e.geometry && e.model.name === 'lanternino'; });
    await p.click('canvas.design-canvas', { position: { x: 10, y: 10 } });
    await p.keyboard.press('Space');
    /* Measure three seconds of steady playing, after a half-second warm-up. */
    await p.waitForTimeout(500);
    await editor(() => window.linkageStudio.editor.resetStats());
    await p.waitForTimeout(3000);
    state.fps = await editor(() => window.linkageStudio.editor.frameStats());
    await shot('18-lanternino');
    await p.keyboard.press('Space');
    assert.ok(state.fps.frames > 30, `frames were drawn: ${JSON.stringify(state.fps)}`);
    assert.ok(state.fps.drawMsPerFrame < 16, `a frame draws within a 60 Hz budget: ${state.fps.drawMsPerFrame} ms`);
    assert.ok(state.fps.fps >= 50, `lanternino plays at ${state.fps.fps.toFixed(1)} fps`);
});

stage('readable at 1280x800 and on a large monitor', async () => {
    const p = state.page;
    /* Nothing of the editor is cut off at 1280x800: the side panel scrolls, the main column fits. */
    const over = await editor(() => {
        const m = document.querySelector('.editor-main').getBoundingClientRect();
        return { bottom: m.bottom, h: window.innerHeight, w: m.width };
    });
    assert.ok(over.bottom <= over.h + 1, `editor fits the window: ${JSON.stringify(over)}`);
    await p.setViewportSize({ width: 2200, height: 1300 });
    await p.waitForTimeout(300);
    /* The canvas backing store follows the new size (sharp, not stretched). */
    const sz = await editor(() => { const c = document.querySelector('canvas.design-canvas'); return [c.width, c.clientWidth, c.height, c.clientHeight]; });
    assert.equal(sz[0], sz[1]);
    assert.equal(sz[2], sz[3]);
    await shot('19-large-monitor');
    await p.setViewportSize({ width: 1280, height: 800 });
    /* Focus is visible: tab to the first button of the timeline. */
    await p.focus('.timeline .play');
    const ring = await editor(() => getComputedStyle(document.activeElement).boxShadow);
    assert.notEqual(ring, 'none');
});

test('the browser console stayed free of errors', () => {
    assert.equal(missing, null, `not run: ${missing}`);
    assert.ok(state.page, 'not run: the browser did not start');
    assert.deepEqual(state.errors, []);
});
