/*
 * The step tree of a design (GET /api/v1/designs/{id}/steps) and the navigation state of
 * undo, redo and branching on it. Every change is a new step whose parent is the step it
 * was made from, so the history is a tree and nothing is overwritten: undo moves the
 * current step to its parent, redo to a child, and a change made from an older step
 * starts a branch. Redo remembers the way back down: after undoing from X to its parent
 * P (or jumping from deep in one branch to an ancestor), redo from P goes to X again;
 * where nothing is remembered it takes the newest child.
 *
 * Pure: a History holds the tree and the remembered choices and is updated with the
 * steps document after every move; the editor turns its targets into checkout calls.
 */

function idNum(id) {
    const n = Number(id);
    return Number.isFinite(n) ? n : 0;
}

function byId(a, b) {
    return idNum(a) - idNum(b) || String(a).localeCompare(String(b));
}

/*
 * The tree of steps document `doc` ({current, root, version, steps: [{id, parent, kind,
 * summary, motors_remaining, created_at}]}): {nodes: Map id -> node, root, current,
 * version}; a node is {id, parent, children (ids, oldest first), kind, summary,
 * motorsRemaining, createdAt, depth}.
 */
export function buildTree(doc) {
    const nodes = new Map();
    for (const s of doc.steps || []) {
        const id = String(s.id);
        nodes.set(id, {
            id,
            parent: s.parent === null || s.parent === undefined ? null : String(s.parent),
            children: [],
            kind: s.kind || 'step',
            summary: s.summary || {},
            motorsRemaining: Array.isArray(s.motors_remaining) ? s.motors_remaining : [],
            createdAt: s.created_at || null,
            depth: 0,
        });
    }
    let root = doc.root !== undefined && doc.root !== null ? String(doc.root) : null;
    for (const n of nodes.values()) {
        if (n.parent !== null && nodes.has(n.parent)) nodes.get(n.parent).children.push(n.id);
        else if (root === null || !nodes.has(root)) root = n.id;
    }
    for (const n of nodes.values()) n.children.sort(byId);
    /* Depths from the root, iteratively (trees can be long). */
    const stack = root !== null && nodes.has(root) ? [[root, 0]] : [];
    while (stack.length) {
        const [id, d] = stack.pop();
        const n = nodes.get(id);
        n.depth = d;
        for (const c of n.children) stack.push([c, d + 1]);
    }
    const current = doc.current !== undefined && doc.current !== null
        ? String(doc.current) : root;
    return { nodes, root, current, version: doc.version };
}

/* Ids from the root down to `id` (empty if `id` is unknown). */
export function pathTo(tree, id) {
    const path = [];
    const seen = new Set();
    for (let n = tree.nodes.get(String(id)); n && !seen.has(n.id);
        n = n.parent === null ? null : tree.nodes.get(n.parent)) {
        seen.add(n.id);
        path.push(n.id);
    }
    return path.reverse();
}

/* Whether step `a` is `b` or one of its ancestors. */
export function isAncestor(tree, a, b) {
    return pathTo(tree, b).includes(String(a));
}

/*
 * Rows for drawing the tree as an indented list, in depth-first order: a step's first
 * child continues its line at the same indent, every later child starts a branch one
 * level further in. Each row is {id, node, indent, branchStart, current, onPath}
 * (onPath: an ancestor of the current step).
 */
export function treeRows(tree) {
    const rows = [];
    if (tree.root === null || !tree.nodes.has(tree.root)) return rows;
    const onPath = new Set(pathTo(tree, tree.current));
    const stack = [[tree.root, 0, false]];
    while (stack.length) {
        const [id, indent, branchStart] = stack.pop();
        const node = tree.nodes.get(id);
        rows.push({ id, node, indent, branchStart, current: id === tree.current,
            onPath: onPath.has(id) && id !== tree.current });
        const kids = node.children;
        /* Push in reverse so the first child is visited first. */
        for (let i = kids.length - 1; i >= 0; i--)
            stack.push([kids[i], i === 0 ? indent : indent + 1, i > 0]);
    }
    return rows;
}

/* Undo / redo state over a step tree. */
export class History {
    constructor(doc) {
        this.choice = new Map(); /* parent id -> child id that redo goes to */
        this.tree = buildTree(doc || { steps: [] });
        this.remember(this.tree.current);
    }

    /* Remember the way from the root down to `id`. */
    remember(id) {
        const path = pathTo(this.tree, id);
        for (let i = 1; i < path.length; i++) this.choice.set(path[i - 1], path[i]);
    }

    /*
     * Take a new steps document. When the current step moved up to an ancestor of the
     * old one (undo, or a jump back), the way down to the old step is remembered for
     * redo; otherwise the way to the new current step is.
     */
    update(doc) {
        const old = this.tree.current;
        this.tree = buildTree(doc);
        const cur = this.tree.current;
        if (old !== null && this.tree.nodes.has(old) && isAncestor(this.tree, cur, old))
            this.remember(old);
        else this.remember(cur);
    }

    get current() {
        return this.tree.current;
    }

    currentNode() {
        return this.tree.nodes.get(this.tree.current) || null;
    }

    /* The step undo goes to (the current step's parent), or null at the root. */
    undoTarget() {
        const n = this.currentNode();
        return n && n.parent !== null && this.tree.nodes.has(n.parent) ? n.parent : null;
    }

    /* The step redo goes to: the remembered child, else the newest one; null at a leaf. */
    redoTarget() {
        const n = this.currentNode();
        if (!n || !n.children.length) return null;
        const c = this.choice.get(n.id);
        return c && n.children.includes(c) ? c : n.children[n.children.length - 1];
    }

    canUndo() {
        return this.undoTarget() !== null;
    }

    canRedo() {
        return this.redoTarget() !== null;
    }

    rows() {
        return treeRows(this.tree);
    }
}
