/*
 * Linkage Studio's entry point: the session (the service keeps it in an HttpOnly
 * cookie; the page remembers only that it signed in, so it asks GET /me at start only
 * then), the header, and the hash routes of the screens.
 */
import * as api from './api.js';
import { Router } from './ui/router.js';
import { showError, toast } from './ui/notify.js';
import { mountSignIn, mountSignUp } from './ui/auth.js';
import { mountTeams, mountTeam } from './ui/teams.js';
import { mountProject } from './ui/project.js';
import { mountEditor } from './ui/editor.js';
import { mountJobs } from './ui/jobs.js';
import { mountCharacter } from './ui/character.js';

const SIGNED_IN = 'linkage-studio.signed-in';
const PUBLIC = new Set([mountSignIn, mountSignUp]);

const main = document.getElementById('main');
const nav = document.querySelector('.app-nav');
const userBox = document.querySelector('.user');
const userName = document.querySelector('.user-name');

const app = {
    user: null,
    current: null,
    router: null,
    signedIn(user) {
        app.user = user;
        try {
            localStorage.setItem(SIGNED_IN, '1');
        } catch {
            /* Private mode: the session still works for this page. */
        }
        header();
        const back = sessionStorage.getItem('linkage-studio.after-sign-in');
        sessionStorage.removeItem('linkage-studio.after-sign-in');
        app.router.go(back || '#/teams');
    },
    signedOut() {
        app.user = null;
        try {
            localStorage.removeItem(SIGNED_IN);
        } catch {
            /* ignore */
        }
        header();
        app.router.go('#/signin');
    },
};

function header() {
    nav.hidden = !app.user;
    userBox.hidden = !app.user;
    userName.textContent = app.user ? app.user.name || app.user.email : '';
}

document.querySelector('.sign-out').addEventListener('click', async () => {
    try {
        await api.signOut();
    } catch (e) {
        if (e.status !== 401) showError(e, 'auth');
    }
    toast('Signed out.');
    app.signedOut();
});

function route(match, hash) {
    if (app.current && app.current.unmount) app.current.unmount();
    app.current = null;
    let view = match ? match.view : null;
    if (!view) {
        app.router.go(app.user ? '#/teams' : '#/signin');
        return;
    }
    if (!app.user && !PUBLIC.has(view)) {
        sessionStorage.setItem('linkage-studio.after-sign-in', hash);
        app.router.go('#/signin');
        return;
    }
    for (const a of nav.querySelectorAll('a'))
        a.setAttribute('aria-current', hash.startsWith(a.getAttribute('href')) ? 'page' : 'false');
    document.body.dataset.view = view.name;
    app.current = view(main, match.params, app) || {};
}

/* An expired session anywhere sends the designer to sign in, back here afterwards. */
window.addEventListener('linkage-studio:unauthenticated', () => {
    if (!app.user) return;
    sessionStorage.setItem('linkage-studio.after-sign-in', location.hash);
    toast('Your session has ended. Please sign in again.', 'error');
    app.user = null;
    try {
        localStorage.removeItem(SIGNED_IN);
    } catch {
        /* ignore */
    }
    header();
    app.router.go('#/signin');
});

async function start() {
    app.router = new Router([
        ['/signin', mountSignIn],
        ['/signup', mountSignUp],
        ['/teams', mountTeams],
        ['/teams/:team', mountTeam],
        ['/projects/:project', mountProject],
        ['/designs/:design', mountEditor],
        ['/jobs', mountJobs],
        ['/character', mountCharacter],
    ], route);
    let remembered = false;
    try {
        remembered = localStorage.getItem(SIGNED_IN) === '1';
    } catch {
        remembered = false;
    }
    if (remembered) {
        try {
            const r = await api.me();
            app.user = r.user;
        } catch (e) {
            if (e.status !== 401) showError(e, 'auth');
            try {
                localStorage.removeItem(SIGNED_IN);
            } catch {
                /* ignore */
            }
        }
    }
    header();
    if (!location.hash || location.hash === '#' || location.hash === '#/') app.router.go(app.user ? '#/teams' : '#/signin');
    else app.router.dispatch();
}

start();
