/*
 * Every error the service can answer (server/http: {"error": {code, message, field}}),
 * said in a designer's words. `context` names what the designer was doing ("search",
 * "commit", "upload", ...) where that changes the advice.
 */

const FIELD_NAMES = {
    email: 'email', password: 'password', name: 'name', role: 'role', evals: 'evaluations',
    seed: 'seed', priority: 'priority', not_before: 'start time', motor: 'motor',
    a: 'first component', b: 'second component', candidate: 'candidate', count: 'count',
    tension: 'tension', chain: 'joint chain', frames: 'frame range', bvh: 'BVH file',
    plane: 'plane', samples: 'samples',
};

function fieldName(f) {
    if (!f) return null;
    if (f.startsWith('assembly')) return `the file (${f.replace(/^assembly\.?/, '') || 'document'})`;
    return FIELD_NAMES[f] || f;
}

/* The message for `err` (an ApiError, a network failure or any Error). */
export function describeError(err, context = '') {
    if (!err) return 'Something went wrong.';
    const msg = err.message || '';
    const field = fieldName(err.field);
    switch (err.code) {
    case 'network':
        return 'The Linkage Studio service cannot be reached. Check your connection; ' +
            'nothing was changed, so you can simply try again.';
    case 'unauthenticated':
    case 'invalid_token':
        return 'Your session has ended. Please sign in again.';
    case 'invalid_credentials':
        return 'That email and password do not match an account.';
    case 'email_taken':
        return 'An account with this email already exists. Sign in instead.';
    case 'forbidden': {
        const role = /needs the (\w+) role/.exec(msg);
        return `You need the ${role ? role[1] : 'editor'} role in this team for that. ` +
            'Ask a team owner to change your role.';
    }
    case 'csrf':
        return 'The browser refused to send this change safely. Reload the page and try again.';
    case 'not_found':
    case 'no_route':
        if (err.code === 'no_route' && context === 'shape')
            return 'This server cannot shape links yet (its route is missing). Your design is unchanged.';
        if (err.code === 'no_route' && context === 'bvh')
            return 'This server cannot make designs from BVH files yet (its route is missing).';
        if (err.field === 'step') return 'That step is not part of this design (any more).';
        return 'This no longer exists, or you are not a member of its team.';
    case 'user_not_found':
        return 'There is no Linkage Studio account with that email. They need to sign up first.';
    case 'already_member':
        return 'That person is already a member of this team.';
    case 'last_owner':
        return 'A team needs at least one owner. Make someone else an owner first.';
    case 'invalid_assembly':
        return `This file is not a character Linkage Studio can use: ${msg}.`;
    case 'stale_version':
        return 'Someone on your team changed this design first.';
    case 'version_required':
        return 'The design version was missing from the request. Reload the design and try again.';
    case 'search_failed':
        return context === 'pair'
            ? `No link between those two components can take over this motor (${msg}). ` +
              'Pick another pair, or search all pairs.'
            : `No link can take over this motor (${msg}). Try another motor.`;
    case 'design_finished':
        return 'Every joint motor has been replaced: the mechanism is complete. ' +
            'You can optimize it or export it.';
    case 'invalid_auxiliary':
        return `That auxiliary link cannot follow the motion through the whole cycle (${msg}). ` +
            'Pick points closer together, or on other components.';
    case 'invalid_candidate':
        return `That candidate does not move through the whole cycle once built (${msg}). ` +
            'Pick another one.';
    case 'no_search':
        return 'These candidates are out of date for the current step. Search again.';
    case 'simulation_failed':
        return `The current step cannot be moved through a whole cycle: ${msg}. ` +
            'Undo to a step that works.';
    case 'invalid_bvh':
        return `This BVH file cannot be read: ${msg}.`;
    case 'unknown_joint':
        return `The chain names a joint the file does not have: ${msg}.`;
    case 'nothing_to_shape':
        return 'There is nothing to shape: no component has two or more pins.';
    case 'method_not_allowed':
        return context === 'shape' || context === 'bvh'
            ? 'This server does not offer that yet (its route is missing).'
            : `The request was not understood: ${msg}.`;
    case 'nothing_to_optimize':
        return 'There is nothing to optimize yet: replace at least one motor with a link first.';
    case 'job_finished':
        return 'That job has already finished.';
    case 'cannot_export':
        return `These parts cannot be made as they are (${msg}). ` +
            'Try smaller pin holes, a larger sheet, or optimize the design first.';
    case 'rate_limited': {
        const s = err.retryAfter || (/(\d+) seconds?/.exec(msg) || [])[1];
        return `That was a lot of requests in a row. Wait ${s ? `${s} seconds` : 'a moment'} and try again.`;
    }
    case 'body_too_large':
        return 'That is too large to send: the file is bigger than the service accepts.';
    case 'not_implemented':
        return context === 'optimize'
            ? 'Optimization is not available on this server yet. Your settings are kept.'
            : 'This is not available on this server yet.';
    case 'unsupported_media_type':
    case 'missing_body':
    case 'unknown_field':
    case 'wrong_type':
    case 'missing_field':
    case 'conflicting_fields':
    case 'invalid_query':
    case 'too_deep':
    case 'duplicate_key':
    case 'number_out_of_range':
    case 'nul_character':
        if (context === 'upload')
            return `This file cannot be sent as it is (${msg}). Check that it is a plain linkage-assembly document.`;
        return `The request was not understood${field ? ` (${field})` : ''}: ${msg}. ` +
            'This is a bug in Linkage Studio; reloading the page may help.';
    case 'invalid_field':
        return field ? `Please check the ${field}: ${msg}.` : `Please check your input: ${msg}.`;
    case 'internal':
        return 'Something went wrong on the server. Your design is saved up to its last ' +
            'step; try again in a moment.';
    case 'unavailable':
        return 'The service is busy or restarting. Try again in a moment.';
    default:
        break;
    }
    if (err.name === 'AssemblyError')
        return `This file is not a character Linkage Studio can use: ${msg}.`;
    if (err.name === 'SyntaxError') return 'This file is not valid JSON.';
    if (err.status >= 500) return 'Something went wrong on the server. Try again in a moment.';
    if (err.status === 409) return `That conflicts with a change someone made: ${msg}.`;
    return msg ? `${msg.charAt(0).toUpperCase()}${msg.slice(1)}.`.replace(/\.\.$/, '.')
        : 'Something went wrong.';
}
