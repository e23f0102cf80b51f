/*
 * The 3D preview of a multi-plane character (docs/CHARACTER.md): upload a
 * linkage-character document whose linkages are inline (or take the Dragon example),
 * the service simulates it, and the page draws every linkage on its plane in 3D: orbit by
 * dragging, zoom with the wheel, play, pause and scrub.
 */
import * as api from '../api.js';
import { h, clear } from './dom.js';
import { showError, toast } from './notify.js';
import { camera, fit, orbit, project } from '../geom/orbit.js';

const COLOURS = ['#2563eb', '#d97706', '#059669', '#db2777', '#7c3aed', '#0891b2'];

export function mountCharacter(root) {
    const canvas = h('canvas', { class: 'stage3d', width: 960, height: 560, tabindex: '0',
        'aria-label': '3D preview of the character: drag to orbit, wheel to zoom' });
    const file = h('input', { type: 'file', accept: '.json,application/json', 'aria-label': 'Character file' });
    const play = h('button', { type: 'button' }, 'Pause');
    const scrub = h('input', { type: 'range', min: '0', max: '99', value: '0', 'aria-label': 'Phase' });
    const info = h('p', { class: 'muted', 'aria-live': 'polite' }, 'Upload a linkage-character document with inline assemblies, or open the Dragon.');
    const example = h('button', { type: 'button', class: 'primary' }, 'Open the Dragon example');
    clear(root, h('div', { class: 'page' }, h('h1', {}, 'Character in 3D'),
        h('p', { class: 'lead' }, 'Several planar linkages on their own planes, turned by one input (the paper’s Dragon).'),
        h('div', { class: 'button-row' }, example, file), info, canvas,
        h('div', { class: 'button-row' }, play, scrub)));
    const ctx = canvas.getContext('2d');
    let doc = null, motion = null, cam = camera(0.7, 0.35), frame = 0, playing = true;
    let raf = 0, last = 0, drag = null;

    async function load(character) {
        info.textContent = 'Simulating…';
        try {
            const r = await api.characterMotion(character);
            doc = character;
            motion = r.motion;
            frame = 0;
            scrub.max = String(motion.samples - 1);
            cam = fit(camera(cam.yaw, cam.pitch), Object.values(motion.pins).flat(), canvas.width, canvas.height);
            info.textContent = `${motion.name || 'character'}: ${motion.linkages.length} linkages, ` +
                `${motion.valid ? 'every one moves through the whole cycle' : 'some linkage does not move validly'}.`;
        } catch (e) {
            info.textContent = '';
            showError(e, 'character');
        }
    }

    example.addEventListener('click', async () => {
        try {
            const res = await fetch('examples/dragon.character.json');
            await load(await res.json());
        } catch (e) {
            showError(e, 'character');
        }
    });
    file.addEventListener('change', async () => {
        const f = file.files && file.files[0];
        if (!f) return;
        try {
            await load(JSON.parse(await f.text()));
        } catch (e) {
            toast(`That file is not valid JSON: ${e.message}`, 'error');
        }
    });
    play.addEventListener('click', () => {
        playing = !playing;
        play.textContent = playing ? 'Pause' : 'Play';
    });
    scrub.addEventListener('input', () => {
        frame = Number(scrub.value);
        playing = false;
        play.textContent = 'Play';
    });
    canvas.addEventListener('pointerdown', (e) => {
        drag = { x: e.clientX, y: e.clientY };
        canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener('pointermove', (e) => {
        if (!drag) return;
        cam = orbit(cam, e.clientX - drag.x, e.clientY - drag.y);
        drag = { x: e.clientX, y: e.clientY };
    });
    canvas.addEventListener('pointerup', () => { drag = null; });
    canvas.addEventListener('wheel', (e) => {
        e.preventDefault();
        cam = { ...cam, scale: cam.scale * Math.exp(-e.deltaY * 0.001) };
    }, { passive: false });

    function draw() {
        ctx.clearRect(0, 0, canvas.width, canvas.height);
        if (!motion) return;
        const j = Math.floor(frame) % motion.samples;
        const segs = [];
        motion.linkages.forEach((l, li) => {
            const src = doc.linkages.find((x) => x.id === l.id);
            if (!src || !src.assembly) return;
            const a = src.assembly;
            for (const c of a.components) {
                const pts = a.pins.filter((p) => p.a === c.id || p.b === c.id)
                    .map((p) => motion.pins[`${l.id}/${p.id}`]).filter(Boolean).map((t) => project(cam, t[j]));
                for (let k = 1; k < pts.length; k++)
                    segs.push({ a: pts[k - 1], b: pts[k], colour: c.fixed ? '#94a3b8' : COLOURS[li % COLOURS.length] });
                if (c.fixed && pts.length > 2) segs.push({ a: pts[pts.length - 1], b: pts[0], colour: '#94a3b8' });
            }
        });
        /* Far first, so near links cover far ones. */
        segs.sort((s, t) => (t.a[2] + t.b[2]) - (s.a[2] + s.b[2]));
        ctx.lineCap = 'round';
        for (const s of segs) {
            ctx.strokeStyle = s.colour;
            ctx.lineWidth = 5;
            ctx.beginPath();
            ctx.moveTo(s.a[0], s.a[1]);
            ctx.lineTo(s.b[0], s.b[1]);
            ctx.stroke();
        }
        for (const track of Object.values(motion.markers)) {
            ctx.strokeStyle = 'rgba(22, 163, 74, 0.6)';
            ctx.lineWidth = 1.5;
            ctx.beginPath();
            track.forEach((p, k) => {
                const q = project(cam, p);
                if (k) ctx.lineTo(q[0], q[1]);
                else ctx.moveTo(q[0], q[1]);
            });
            ctx.closePath();
            ctx.stroke();
            const q = project(cam, track[j]);
            ctx.fillStyle = '#16a34a';
            ctx.beginPath();
            ctx.arc(q[0], q[1], 4, 0, 2 * Math.PI);
            ctx.fill();
        }
    }

    function tick(t) {
        if (playing && motion) {
            frame = (frame + (t - last) * motion.samples / 4000) % motion.samples;
            scrub.value = String(Math.floor(frame));
        }
        last = t;
        draw();
        raf = requestAnimationFrame(tick);
    }
    raf = requestAnimationFrame(tick);
    return { unmount() { cancelAnimationFrame(raf); } };
}
