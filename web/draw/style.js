/*
 * The colours and sizes of the design canvas, in one place so the main canvas, the
 * candidate gallery and the legend agree. Sizes are CSS pixels; `compact` is the style
 * of the small gallery canvases.
 */

export const colors = {
    background: '#f8fafc',
    grid: '#e2e8f0',
    gridStrong: '#cbd5e1',
    design: '#2563eb',
    target: '#16a34a',
    motor: '#dc2626',
    motorRing: '#ffffff',
    driver: '#b45309',
    candidate: '#c026d3',
    selection: '#f59e0b',
    pinFill: '#ffffff',
    pinStroke: '#334155',
    text: '#0f172a',
    muted: '#64748b',
};

export const roles = {
    body: { fill: '#e5e7eb', stroke: '#9ca3af' },
    bone: { fill: '#bfdbfe', stroke: '#2563eb' },
    link: { fill: '#99f6e4', stroke: '#0f766e' },
    driver: { fill: '#fed7aa', stroke: '#c2410c' },
    auxiliary: { fill: '#e9d5ff', stroke: '#7e22ce' },
};

export function roleStyle(role) {
    return roles[role] || roles.link;
}

/* Depth layers (docs/FABRICATION.md), back (0) to front: one hue each, repeating. */
export const layerPalette = [
    { fill: '#fde68a', stroke: '#b45309' },
    { fill: '#a7f3d0', stroke: '#047857' },
    { fill: '#bfdbfe', stroke: '#1d4ed8' },
    { fill: '#fbcfe8', stroke: '#be185d' },
    { fill: '#ddd6fe', stroke: '#6d28d9' },
    { fill: '#fed7aa', stroke: '#c2410c' },
    { fill: '#a5f3fc', stroke: '#0e7490' },
    { fill: '#d9f99d', stroke: '#4d7c0f' },
    { fill: '#fecaca', stroke: '#b91c1c' },
    { fill: '#e5e7eb', stroke: '#374151' },
];
const noLayer = { fill: '#f1f5f9', stroke: '#94a3b8' };

/* The style of depth layer `layer` (null: a component without one). */
export function layerStyle(layer) {
    if (layer === null || layer === undefined) return noLayer;
    return layerPalette[layer % layerPalette.length];
}

export const sizes = {
    normal: { bar: 9, outline: 1.5, pin: 3.5, motor: 6.5, marker: 4, path: 1.75, target: 5 },
    compact: { bar: 4, outline: 1, pin: 1.6, motor: 3, marker: 2, path: 1, target: 3 },
};
