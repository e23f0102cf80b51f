/*
 * The one place that knows the service's URLs: a function per route of linkaged's route
 * table (server/http/http_routes.c), JSON in and out. The browser authenticates with the
 * HttpOnly session cookie that sign-in sets; every request sends
 * `X-Requested-With: linkage-studio`, which the service requires of cookie-authenticated
 * writes (cross-site request protection). An answer that is not 2xx becomes an ApiError
 * carrying the status and the service's {"error": {code, message, field}} (and, for a
 * 409 on a design, the current design the service sends along). A 401 outside sign-in
 * also fires the window event "linkage-studio:unauthenticated" so the page can ask the
 * designer to sign in again.
 */

const BASE = '/api/v1';

export class ApiError extends Error {
    constructor(status, body, fallback) {
        const e = (body && body.error) || {};
        super(e.message || fallback || `request failed (${status})`);
        this.name = 'ApiError';
        this.status = status;
        this.code = e.code || (status === 0 ? 'network' : `http_${status}`);
        this.field = e.field || null;
        this.body = body || null;
        this.retryAfter = null;
    }
}

const enc = encodeURIComponent;

async function request(method, path, body, opts = {}) {
    const headers = { 'X-Requested-With': 'linkage-studio', Accept: 'application/json' };
    if (body !== undefined) headers['Content-Type'] = 'application/json';
    if (opts.ifMatch !== undefined) headers['If-Match'] = `"${opts.ifMatch}"`;
    let res;
    try {
        res = await fetch(path, {
            method,
            headers,
            body: body === undefined ? undefined : JSON.stringify(body),
            credentials: 'same-origin',
            signal: opts.signal,
        });
    } catch (e) {
        if (e && e.name === 'AbortError') throw e;
        throw new ApiError(0, null, 'the service cannot be reached');
    }
    if (res.status === 204) return null;
    if (opts.blob && res.ok) return { blob: await res.blob(), headers: res.headers };
    const text = await res.text();
    let json = null;
    try {
        json = text ? JSON.parse(text) : null;
    } catch {
        json = null;
    }
    if (!res.ok) {
        if (res.status === 401 && !path.endsWith('/sessions') && typeof window !== 'undefined')
            window.dispatchEvent(new CustomEvent('linkage-studio:unauthenticated'));
        const err = new ApiError(res.status, json, text && !json ? text.slice(0, 200) : null);
        const ra = res.headers.get('Retry-After');
        if (ra) err.retryAfter = Number(ra);
        throw err;
    }
    if (opts.raw) return { text, json, headers: res.headers };
    return json;
}

const get = (p, o) => request('GET', p, undefined, o);
const post = (p, b, o) => request('POST', p, b === undefined ? {} : b, o);
const patch = (p, b) => request('PATCH', p, b);
const del = (p) => request('DELETE', p);

/* Accounts. */
export const signUp = (email, password, name) => post(`${BASE}/users`, { email, password, name });
export const signIn = (email, password) => post(`${BASE}/sessions`, { email, password });
export const signOut = () => del(`${BASE}/sessions/current`);
export const me = () => get(`${BASE}/me`);

/* Teams and members. */
export const teams = () => get(`${BASE}/teams`);
export const createTeam = (name) => post(`${BASE}/teams`, { name });
export const team = (id) => get(`${BASE}/teams/${enc(id)}`);
export const addMember = (teamId, email, role) =>
    post(`${BASE}/teams/${enc(teamId)}/members`, { email, role });
export const updateMember = (teamId, userId, role) =>
    patch(`${BASE}/teams/${enc(teamId)}/members/${enc(userId)}`, { role });
export const removeMember = (teamId, userId) =>
    del(`${BASE}/teams/${enc(teamId)}/members/${enc(userId)}`);

/* Projects. */
export const projects = (teamId) => get(`${BASE}/teams/${enc(teamId)}/projects`);
export const createProject = (teamId, name) =>
    post(`${BASE}/teams/${enc(teamId)}/projects`, { name });
export const project = (id) => get(`${BASE}/projects/${enc(id)}`);
export const renameProject = (id, name) => patch(`${BASE}/projects/${enc(id)}`, { name });
export const deleteProject = (id) => del(`${BASE}/projects/${enc(id)}`);

/* Designs. */
export const designs = (projectId) => get(`${BASE}/projects/${enc(projectId)}/designs`);
export const createDesign = (projectId, name, assembly) =>
    post(`${BASE}/projects/${enc(projectId)}/designs`, { name, assembly });
export const design = (id) => get(`${BASE}/designs/${enc(id)}`);
export const motion = (id) => get(`${BASE}/designs/${enc(id)}/motion`);
export const steps = (id) => get(`${BASE}/designs/${enc(id)}/steps`);
/* {motor, a?, b?, count?, seed?} -> {step, version, candidates: [...]} */
export const candidates = (id, query, signal) =>
    post(`${BASE}/designs/${enc(id)}/candidates`, query, { signal });
export const commitCandidate = (id, version, candidate) =>
    post(`${BASE}/designs/${enc(id)}/steps`, { version, candidate });
export const commitAuxiliary = (id, version, auxiliary) =>
    post(`${BASE}/designs/${enc(id)}/steps`, { version, auxiliary });
export const checkout = (id, version, step) =>
    post(`${BASE}/designs/${enc(id)}/checkout`, { version, step: String(step) });
/* Shape the links of the current step as curves, a new step: {design}. `links`: optional
 * per-link tensions {componentId: tension}. */
export const shapeLinks = (id, version, tension, links) =>
    post(`${BASE}/designs/${enc(id)}/shape`, { version, tension, ...(links ? { links } : {}) });
/* A design from a BVH upload: {name, bvh, chain, plane?, frames?: [a, b], samples?, scale?,
 * units?} -> {design}. */
export const createDesignFromBvh = (projectId, body) =>
    post(`${BASE}/projects/${enc(projectId)}/designs/bvh`, body);
/* The current step as a file: {text, filename}. */
export async function exportDesign(id, format = 'json') {
    const r = await request('GET', `${BASE}/designs/${enc(id)}/export?format=${enc(format)}`,
        undefined, { raw: true });
    const cd = r.headers.get('Content-Disposition') || '';
    const m = /filename="([^"]+)"/.exec(cd);
    return { text: r.text, filename: m ? m[1] : `design-${id}.${format}` };
}

/* Fabrication files of the current step (svg, dxf, stl): {blob, filename}. */
export async function exportParts(id, format, params = {}) {
    const q = new URLSearchParams({ format, ...params }).toString();
    const r = await request('GET', `${BASE}/designs/${enc(id)}/export?${q}`, undefined, { blob: true });
    const cd = r.headers.get('Content-Disposition') || '';
    const m = /filename="([^"]+)"/.exec(cd);
    return { blob: r.blob, filename: m ? m[1] : `design-${id}.${format}` };
}

/* Multi-plane characters (docs/CHARACTER.md): the 3D motion of an inline document. */
export const characterMotion = (character) => post(`${BASE}/characters/motion`, { character });

/* Optimization jobs. */
export const optimize = (id, params) => post(`${BASE}/designs/${enc(id)}/optimize`, params);
export const jobs = (designId) =>
    get(`${BASE}/jobs${designId ? `?design=${enc(designId)}` : ''}`);
export const job = (id) => get(`${BASE}/jobs/${enc(id)}`);
export const cancelJob = (id) => post(`${BASE}/jobs/${enc(id)}/cancel`);
export const pauseJob = (id) => post(`${BASE}/jobs/${enc(id)}/pause`);
export const resumeJob = (id) => post(`${BASE}/jobs/${enc(id)}/resume`);
/* The Server-Sent Events stream of a job's progress ("progress" and "end" events). */
export const jobEvents = (id) => new EventSource(`${BASE}/jobs/${enc(id)}/events`);

/* The bundled example characters (static files next to the front end). */
export const examples = () => get('examples/index.json');
export const example = (file) => get(`examples/${enc(file)}`);
