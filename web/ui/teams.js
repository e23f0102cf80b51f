/*
 * Teams: the list of the caller's teams with a form to create one, and a team's page
 * with its members (roles owner, editor, viewer; owners change roles and remove
 * members) and its projects.
 */
import * as api from '../api.js';
import { h, clear, field } from './dom.js';
import { showError, toast } from './notify.js';
import { when } from './format.js';

const ROLES = ['owner', 'editor', 'viewer'];

export function mountTeams(root, params, app) {
    const list = h('ul', { class: 'list', 'aria-label': 'Your teams' });
    const name = h('input', { type: 'text', name: 'team-name', required: true, placeholder: 'e.g. Creature Lab' });
    const create = h('form', { class: 'inline-form', 'aria-label': 'Create a team' },
        field('New team name', name), h('button', { type: 'submit', class: 'primary' }, 'Create team'));
    create.addEventListener('submit', async (ev) => {
        ev.preventDefault();
        if (!name.value.trim()) return name.focus();
        try {
            const r = await api.createTeam(name.value.trim());
            toast(`Team “${r.team.name}” created.`);
            app.router.go(`#/teams/${r.team.id}`);
        } catch (e) {
            showError(e, 'team');
        }
    });
    clear(root, h('div', { class: 'page' }, h('h1', {}, 'Teams'),
        h('p', { class: 'lead' }, 'Designs live in projects, and projects belong to a team. Pick a team or start one.'),
        list, create));
    api.teams().then((r) => {
        clear(list, ...(r.teams.length ? r.teams.map((t) => h('li', {},
            h('a', { href: `#/teams/${t.id}`, class: 'item-link' }, t.name),
            h('span', { class: 'badge' }, t.role))) : [h('li', { class: 'empty' }, 'You are not in a team yet.')]));
    }).catch((e) => showError(e, 'teams'));
    return {};
}

export function mountTeam(root, params, app) {
    const id = params.team;
    const title = h('h1', {}, 'Team');
    const members = h('table', { class: 'table', 'aria-label': 'Members' });
    const projects = h('ul', { class: 'list', 'aria-label': 'Projects' });
    const email = h('input', { type: 'email', name: 'member-email', required: true });
    const role = h('select', { name: 'member-role' }, ROLES.map((r) => h('option', { value: r, selected: r === 'editor' }, r)));
    const addForm = h('form', { class: 'inline-form', 'aria-label': 'Add a member' },
        field('Member email', email), field('Role', role), h('button', { type: 'submit' }, 'Add member'));
    const pname = h('input', { type: 'text', name: 'project-name', required: true, placeholder: 'e.g. Satyr' });
    const projForm = h('form', { class: 'inline-form', 'aria-label': 'Create a project' },
        field('New project name', pname), h('button', { type: 'submit', class: 'primary' }, 'Create project'));
    let myRole = 'viewer';

    async function load() {
        try {
            const [t, p] = await Promise.all([api.team(id), api.projects(id)]);
            myRole = t.team.role;
            title.textContent = t.team.name;
            renderMembers(t.team.members || []);
            clear(projects, ...(p.projects.length ? p.projects.map((x) => h('li', {},
                h('a', { href: `#/projects/${x.id}`, class: 'item-link' }, x.name),
                h('span', { class: 'muted' }, `updated ${when(x.updated_at)}`))) : [h('li', { class: 'empty' }, 'No projects yet.')]));
            addForm.hidden = myRole !== 'owner';
            projForm.hidden = myRole === 'viewer';
        } catch (e) {
            showError(e, 'team');
        }
    }

    function renderMembers(list) {
        clear(members, h('thead', {}, h('tr', {}, h('th', {}, 'Name'), h('th', {}, 'Email'), h('th', {}, 'Role'), h('th', {}, h('span', { class: 'sr-only' }, 'Actions')))),
            h('tbody', {}, list.map((m) => {
                const sel = h('select', { 'aria-label': `Role of ${m.name}`, disabled: myRole !== 'owner' },
                    ROLES.map((r) => h('option', { value: r, selected: r === m.role }, r)));
                sel.addEventListener('change', async () => {
                    try {
                        await api.updateMember(id, m.user, sel.value);
                        toast(`${m.name} is now ${sel.value}.`);
                    } catch (e) {
                        showError(e, 'member');
                    }
                    load();
                });
                const rm = myRole === 'owner' ? h('button', { type: 'button', class: 'link danger',
                    'aria-label': `Remove ${m.name}`, onclick: async () => {
                        try {
                            await api.removeMember(id, m.user);
                            toast(`${m.name} was removed from the team.`);
                        } catch (e) {
                            showError(e, 'member');
                        }
                        load();
                    } }, 'Remove') : null;
                return h('tr', {}, h('td', {}, m.name), h('td', {}, m.email), h('td', {}, sel), h('td', {}, rm));
            })));
    }

    addForm.addEventListener('submit', async (ev) => {
        ev.preventDefault();
        try {
            await api.addMember(id, email.value.trim(), role.value);
            toast(`${email.value.trim()} added as ${role.value}.`);
            email.value = '';
            load();
        } catch (e) {
            showError(e, 'member');
        }
    });
    projForm.addEventListener('submit', async (ev) => {
        ev.preventDefault();
        if (!pname.value.trim()) return pname.focus();
        try {
            const r = await api.createProject(id, pname.value.trim());
            toast(`Project “${r.project.name}” created.`);
            app.router.go(`#/projects/${r.project.id}`);
        } catch (e) {
            showError(e, 'project');
        }
    });
    clear(root, h('div', { class: 'page' },
        h('nav', { class: 'crumbs', 'aria-label': 'Breadcrumb' }, h('a', { href: '#/teams' }, 'Teams')),
        title,
        h('div', { class: 'columns' },
            h('section', { 'aria-labelledby': 'projects-h' }, h('h2', { id: 'projects-h' }, 'Projects'), projects, projForm),
            h('section', { 'aria-labelledby': 'members-h' }, h('h2', { id: 'members-h' }, 'Members'), members, addForm))));
    load();
    return {};
}
