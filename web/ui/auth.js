/* Sign up and sign in. Signing up signs in straight away. */
import * as api from '../api.js';
import { h, clear, field } from './dom.js';
import { describeError } from './errors.js';

function form(title, fields, submitLabel, onSubmit, footer) {
    const error = h('p', { class: 'form-error', role: 'alert' });
    const button = h('button', { type: 'submit', class: 'primary' }, submitLabel);
    const el = h('form', { class: 'card auth-card', novalidate: true },
        h('h1', {}, title), ...fields, error, button, footer);
    el.addEventListener('submit', async (ev) => {
        ev.preventDefault();
        error.textContent = '';
        button.disabled = true;
        try {
            await onSubmit();
        } catch (e) {
            error.textContent = describeError(e, 'auth');
        } finally {
            button.disabled = false;
        }
    });
    return el;
}

export function mountSignIn(root, params, app) {
    const email = h('input', { type: 'email', name: 'email', autocomplete: 'username', required: true });
    const pw = h('input', { type: 'password', name: 'password', autocomplete: 'current-password', required: true });
    const f = form('Sign in to Linkage Studio', [field('Email', email), field('Password', pw)], 'Sign in',
        async () => {
            const r = await api.signIn(email.value.trim(), pw.value);
            app.signedIn(r.user);
        },
        h('p', {}, 'No account yet? ', h('a', { href: '#/signup' }, 'Create one')));
    clear(root, h('div', { class: 'auth-page' }, f));
    email.focus();
    return {};
}

export function mountSignUp(root, params, app) {
    const name = h('input', { type: 'text', name: 'name', autocomplete: 'name', required: true });
    const email = h('input', { type: 'email', name: 'email', autocomplete: 'username', required: true });
    const pw = h('input', { type: 'password', name: 'password', autocomplete: 'new-password', minlength: 8, required: true });
    const f = form('Create your account', [field('Your name', name), field('Email', email),
        field('Password', pw, 'At least 8 characters.')], 'Create account',
    async () => {
        if (pw.value.length < 8) throw new Error('the password needs at least 8 characters');
        await api.signUp(email.value.trim(), pw.value, name.value.trim());
        const r = await api.signIn(email.value.trim(), pw.value);
        app.signedIn(r.user);
    },
    h('p', {}, 'Have an account? ', h('a', { href: '#/signin' }, 'Sign in')));
    clear(root, h('div', { class: 'auth-page' }, f));
    name.focus();
    return {};
}
