import { test } from 'node:test';
import assert from 'node:assert/strict';
import { History, buildTree, pathTo, isAncestor, treeRows } from '../model/history.js';

/* 1 -> 2 -> 3, and a branch 1 -> 4 -> 5; 3 -> 6 a second child of 3? no: 2 -> 6. */
function doc(current, extra = []) {
    const steps = [
        { id: '1', parent: null, kind: 'input' },
        { id: '2', parent: '1', kind: 'candidate' },
        { id: '3', parent: '2', kind: 'candidate' },
        { id: '4', parent: '1', kind: 'candidate' },
        { id: '5', parent: '4', kind: 'candidate' },
        ...extra,
    ];
    return { design: '9', version: 7, root: '1', current, steps };
}

test('buildTree links parents and children, oldest child first, with depths', () => {
    const t = buildTree(doc('3'));
    assert.equal(t.root, '1');
    assert.equal(t.current, '3');
    assert.deepEqual(t.nodes.get('1').children, ['2', '4']);
    assert.equal(t.nodes.get('5').depth, 2);
    assert.deepEqual(pathTo(t, '5'), ['1', '4', '5']);
    assert.deepEqual(pathTo(t, 'x'), []);
    assert.equal(isAncestor(t, '1', '3'), true);
    assert.equal(isAncestor(t, '4', '3'), false);
    /* Numeric ids order numerically, not as text. */
    const t2 = buildTree({ root: 1, current: 1, steps: [{ id: 1, parent: null }, { id: 10, parent: 1 }, { id: 9, parent: 1 }] });
    assert.deepEqual(t2.nodes.get('1').children, ['9', '10']);
});

test('undo goes to the parent; redo comes back the same way', () => {
    const h = new History(doc('3'));
    assert.equal(h.undoTarget(), '2');
    h.update(doc('2'));
    assert.equal(h.undoTarget(), '1');
    h.update(doc('1'));
    assert.equal(h.canUndo(), false);
    /* From the root, redo follows the branch we came down (2), not the newest (4). */
    assert.equal(h.redoTarget(), '2');
    h.update(doc('2'));
    assert.equal(h.redoTarget(), '3');
    h.update(doc('3'));
    assert.equal(h.canRedo(), false);
});

test('without a remembered way, redo takes the newest child', () => {
    const h = new History(doc('1'));
    assert.equal(h.redoTarget(), '4');
});

test('jumping into another branch and undoing twice, redo leads back there', () => {
    const h = new History(doc('3'));
    h.update(doc('5'));
    h.update(doc('1'));
    assert.equal(h.redoTarget(), '4');
    h.update(doc('4'));
    assert.equal(h.redoTarget(), '5');
});

test('a change made from an older step starts a branch and redo follows it', () => {
    const h = new History(doc('3'));
    h.update(doc('2'));
    h.update(doc('6', [{ id: '6', parent: '2', kind: 'candidate' }]));
    assert.deepEqual(h.tree.nodes.get('2').children, ['3', '6']);
    h.update(doc('2', [{ id: '6', parent: '2', kind: 'candidate' }]));
    assert.equal(h.redoTarget(), '6');
});

test('tree rows: first child continues, later children branch one level in', () => {
    const rows = treeRows(buildTree(doc('3')));
    assert.deepEqual(rows.map((r) => [r.id, r.indent, r.branchStart]),
        [['1', 0, false], ['2', 0, false], ['3', 0, false], ['4', 1, true], ['5', 1, false]]);
    assert.deepEqual(rows.filter((r) => r.current).map((r) => r.id), ['3']);
    assert.deepEqual(rows.filter((r) => r.onPath).map((r) => r.id), ['1', '2']);
    assert.deepEqual(treeRows(buildTree({ steps: [] })), []);
});
