/*
 * Hash routes of the single page: "#/teams/3" matches "/teams/:team" with {team: "3"}.
 * The router unmounts the previous view (stopping its animation, streams and keys)
 * before it mounts the next.
 */

export class Router {
    constructor(routes, onRoute) {
        this.routes = routes.map(([pattern, view]) => ({ view,
            parts: pattern.split('/').filter(Boolean) }));
        this.onRoute = onRoute;
        this.listener = () => this.dispatch();
        window.addEventListener('hashchange', this.listener);
    }

    match(hash) {
        const path = (hash || '').replace(/^#/, '').split('?')[0];
        const segs = path.split('/').filter(Boolean).map(decodeURIComponent);
        for (const r of this.routes) {
            if (r.parts.length !== segs.length) continue;
            const params = {};
            let ok = true;
            r.parts.forEach((p, i) => {
                if (p.startsWith(':')) params[p.slice(1)] = segs[i];
                else if (p !== segs[i]) ok = false;
            });
            if (ok) return { view: r.view, params };
        }
        return null;
    }

    dispatch() {
        this.onRoute(this.match(location.hash), location.hash);
    }

    go(hash) {
        if (location.hash === hash) this.dispatch();
        else location.hash = hash;
    }
}
